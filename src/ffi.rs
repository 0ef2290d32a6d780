//! The C boundary shared by the two faces (`fmi2`, `fmi3`): pointer checks,
//! the panic guard around every call, and the FMU state functions, which
//! are the same in both standards up to their names. Each face's exports
//! are thin wrappers of these, so the unsafe code exists once.
//!
//! The safety contract of every function is the FMI standard's: an
//! instance pointer is NULL or an instance returned by the face's
//! instantiate function and not yet freed, array arguments hold the number
//! of elements their length argument says, and calls on one instance are
//! not concurrent. Within that contract nothing here is undefined
//! behaviour; the magic numbers of instances and FMU states additionally
//! catch the common mistakes (a freed or foreign pointer) as long as the
//! memory has not been reused, but cannot make an arbitrary pointer safe.

#![deny(unsafe_op_in_unsafe_fn)]

use crate::fmi::fmu_state::{self, StateBox};
use crate::fmi::instance::Instance;
use crate::fmi::logging::Status;
use crate::fmi::state_machine::Call;
use crate::fmi::value::{Kind, Value};
use std::any::Any;
use std::ffi::c_void;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::ptr;

/// The instance behind `c`, if `c` is non-NULL and looks like one of ours.
///
/// # Safety
/// `c` is NULL or was returned by the face's instantiate function and not
/// yet freed, and no other call on it runs at the same time.
pub(crate) unsafe fn instance<'a>(c: *mut c_void) -> Option<&'a mut Instance> {
    let p = c.cast::<Instance>();
    if p.is_null() || !p.is_aligned() {
        return None;
    }
    // SAFETY: by the contract `p` points to a live, exclusively used
    // Instance (made by Box::into_raw in the face's instantiate function).
    let inst = unsafe { &mut *p };
    inst.has_valid_magic().then_some(inst)
}

/// The snapshot behind an FMU state pointer, if it looks like one of ours.
///
/// # Safety
/// `s` is NULL or was returned by this FMU's get-state or deserialize
/// function and not yet freed.
unsafe fn state_box<'a>(s: *mut c_void) -> Option<&'a mut StateBox> {
    let p = s.cast::<StateBox>();
    if p.is_null() || !p.is_aligned() {
        return None;
    }
    // SAFETY: by the contract `p` points to a live StateBox made by
    // Box::into_raw below; FMU states are not shared between threads.
    let b = unsafe { &mut *p };
    b.has_valid_magic().then_some(b)
}

/// `n` values from `p`; None if `p` is NULL (or misaligned, or `n` absurd)
/// while `n > 0`.
///
/// # Safety
/// If `n > 0` and `p` is non-NULL, `p` points to `n` initialised values
/// that nothing writes during the call.
pub(crate) unsafe fn in_slice<'a, T>(p: *const T, n: usize) -> Option<&'a [T]> {
    if n == 0 {
        return Some(&[]);
    }
    if p.is_null() || !p.is_aligned() || n > isize::MAX as usize / std::mem::size_of::<T>().max(1) {
        return None;
    }
    // SAFETY: non-NULL, aligned, within isize::MAX bytes, and by the
    // contract `n` readable values.
    Some(unsafe { std::slice::from_raw_parts(p, n) })
}

/// Room for `n` values at `p`; None if `p` is NULL (or misaligned, or `n`
/// absurd) while `n > 0`.
///
/// # Safety
/// If `n > 0` and `p` is non-NULL, `p` points to `n` writable values that
/// nothing else reads or writes during the call.
pub(crate) unsafe fn out_slice<'a, T>(p: *mut T, n: usize) -> Option<&'a mut [T]> {
    if n == 0 {
        return Some(&mut []);
    }
    if p.is_null() || !p.is_aligned() || n > isize::MAX as usize / std::mem::size_of::<T>().max(1) {
        return None;
    }
    // SAFETY: non-NULL, aligned, within isize::MAX bytes, and by the
    // contract `n` writable values used by nothing else.
    Some(unsafe { std::slice::from_raw_parts_mut(p, n) })
}

/// One writable value at `p` (an output argument), if `p` is usable.
///
/// # Safety
/// `p` is NULL or points to a writable value that nothing else uses during the call.
pub(crate) unsafe fn out_value<'a, T>(p: *mut T) -> Option<&'a mut T> {
    // SAFETY: forwarded contract, one element.
    unsafe { out_slice(p, 1) }.map(|s| &mut s[0])
}

pub(crate) fn panic_text(payload: &(dyn Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "panic with a non-text payload".to_string()
    }
}

/// Runs one call on the instance behind `c`: the calling-sequence check,
/// then `body`, inside a panic guard. A NULL or foreign `c` is Error with no
/// message, since there is no logger to write to.
///
/// # Safety
/// As [`instance`].
pub(crate) unsafe fn guarded(c: *mut c_void, f: impl Call, body: impl FnOnce(&mut Instance) -> Status) -> Status {
    // SAFETY: the caller's contract is that of `instance`.
    let Some(inst) = (unsafe { instance(c) }) else {
        return Status::Error;
    };
    let outcome = catch_unwind(AssertUnwindSafe(|| match inst.enter(f) {
        Ok(()) => body(&mut *inst),
        Err(status) => status,
    }));
    match outcome {
        Ok(status) => status,
        Err(payload) => {
            // The instance may be half-updated: poison() moves it to Fatal, where
            // nothing but freeing reads it again. Logging must not unwind either.
            let text = panic_text(payload.as_ref());
            let _ = catch_unwind(AssertUnwindSafe(|| inst.poison(f, &text)));
            Status::Fatal
        }
    }
}

pub(crate) fn null_argument(inst: &Instance, name: &str, n: usize) -> Status {
    inst.error(format!("argument {name} is NULL (or misaligned) while its length is {n}"))
}

/// Frees the instance behind `c` (the face's FreeInstance).
///
/// # Safety
/// `c` is NULL or a live instance, freed once.
pub(crate) unsafe fn free_instance(c: *mut c_void, f: impl Call) {
    // SAFETY: the FMI contract: `c` is NULL or a live instance, freed once.
    let Some(inst) = (unsafe { instance(c) }) else { return };
    let _ = catch_unwind(AssertUnwindSafe(|| {
        if inst.enter(f).is_err() {
            return;
        }
        inst.clear_magic();
        // SAFETY: `c` came from Box::into_raw in the face's instantiate
        // function; `inst` is not used after this point, and the importer
        // frees an instance once.
        drop(unsafe { Box::from_raw(c.cast::<Instance>()) });
    }));
}

/// The getters of every face: `value[i]` gets variable `vr[i]` of kind
/// `kind`, converted by `put`.
///
/// # Safety
/// As [`guarded`], and `vr` and `value` hold `nvr` elements.
pub(crate) unsafe fn get_values<T>(
    c: *mut c_void,
    f: impl Call,
    vr: *const u32,
    nvr: usize,
    value: *mut T,
    kind: Kind,
    put: fn(Value) -> T,
) -> Status {
    let body = |inst: &mut Instance| {
        // SAFETY: by the contract `vr` holds `nvr` value references.
        let Some(vrs) = (unsafe { in_slice(vr, nvr) }) else { return null_argument(inst, "vr", nvr) };
        // SAFETY: by the contract `value` has room for `nvr` values.
        let Some(values) = (unsafe { out_slice(value, nvr) }) else { return null_argument(inst, "value", nvr) };
        inst.get(vrs, values, kind, put)
    };
    // SAFETY: forwarded contract.
    unsafe { guarded(c, f, body) }
}

/// The setters of every face.
///
/// # Safety
/// As [`guarded`], and `vr` and `value` hold `nvr` elements.
pub(crate) unsafe fn set_values<T: Copy>(
    c: *mut c_void,
    f: impl Call,
    vr: *const u32,
    nvr: usize,
    value: *const T,
    kind: Kind,
    take: fn(T) -> Value,
) -> Status {
    let body = |inst: &mut Instance| {
        // SAFETY: by the contract `vr` holds `nvr` value references.
        let Some(vrs) = (unsafe { in_slice(vr, nvr) }) else { return null_argument(inst, "vr", nvr) };
        // SAFETY: by the contract `value` holds `nvr` values.
        let Some(values) = (unsafe { in_slice(value, nvr) }) else { return null_argument(inst, "value", nvr) };
        inst.set(vrs, values, kind, take)
    };
    // SAFETY: forwarded contract.
    unsafe { guarded(c, f, body) }
}

/// Get or set of a type the model has no variables of: the value
/// references are checked (any is an error); the values are not touched.
///
/// # Safety
/// As [`guarded`], and `vr` holds `nvr` elements.
pub(crate) unsafe fn absent_values(c: *mut c_void, f: impl Call, vr: *const u32, nvr: usize, value_is_null: bool, type_name: &'static str) -> Status {
    let body = |inst: &mut Instance| {
        // SAFETY: by the contract `vr` holds `nvr` value references.
        let Some(vrs) = (unsafe { in_slice(vr, nvr) }) else { return null_argument(inst, "vr", nvr) };
        if nvr > 0 && value_is_null {
            return null_argument(inst, "value", nvr);
        }
        inst.absent_type(vrs, type_name)
    };
    // SAFETY: forwarded contract.
    unsafe { guarded(c, f, body) }
}

// ---------------------------------------------------------------------------
// FMU states: Get, Set, Free, SerializedSize, Serialize, Deserialize.

/// # Safety
/// As [`guarded`]; `slot` is NULL or writable, `*slot` NULL or a live state.
pub(crate) unsafe fn get_state(c: *mut c_void, f: impl Call, slot: *mut *mut c_void) -> Status {
    let body = |inst: &mut Instance| {
        if slot.is_null() || !slot.is_aligned() {
            return inst.error("argument FMUstate is NULL");
        }
        // SAFETY: non-NULL and aligned; by the contract a writable pointer.
        let slot = unsafe { &mut *slot };
        if slot.is_null() {
            *slot = Box::into_raw(Box::new(StateBox::new(inst.run.clone()))).cast();
            return Status::Ok;
        }
        // A non-NULL state is one returned before, to be reused.
        // SAFETY: by the contract a live state of this FMU.
        match unsafe { state_box(*slot) } {
            Some(b) => {
                b.run = inst.run.clone();
                Status::Ok
            }
            None => inst.error("*FMUstate is neither NULL nor a state of this FMU"),
        }
    };
    // SAFETY: forwarded contract.
    unsafe { guarded(c, f, body) }
}

/// # Safety
/// As [`guarded`]; `state` is NULL or a live state of this FMU.
pub(crate) unsafe fn set_state(c: *mut c_void, f: impl Call, state: *mut c_void) -> Status {
    let body = |inst: &mut Instance| {
        // SAFETY: by the contract NULL or a live state of this FMU.
        match unsafe { state_box(state) } {
            Some(b) => inst.set_state(&b.run),
            None => inst.error("FMUstate is NULL or not a state of this FMU"),
        }
    };
    // SAFETY: forwarded contract.
    unsafe { guarded(c, f, body) }
}

/// # Safety
/// As [`guarded`]; `slot` is NULL or writable, `*slot` NULL or a live state.
pub(crate) unsafe fn free_state(c: *mut c_void, f: impl Call, slot: *mut *mut c_void) -> Status {
    let body = |inst: &mut Instance| {
        // Freeing nothing is fine, like free(NULL).
        if slot.is_null() || !slot.is_aligned() {
            return Status::Ok;
        }
        // SAFETY: non-NULL and aligned; by the contract a writable pointer.
        let slot = unsafe { &mut *slot };
        if slot.is_null() {
            return Status::Ok;
        }
        // SAFETY: by the contract a live state of this FMU.
        let Some(b) = (unsafe { state_box(*slot) }) else {
            return inst.error("*FMUstate is not a state of this FMU");
        };
        b.clear_magic();
        // SAFETY: the pointer came from Box::into_raw in get_state or
        // deserialize_state; `b` is not used after this point.
        drop(unsafe { Box::from_raw(slot.cast::<StateBox>()) });
        *slot = ptr::null_mut();
        Status::Ok
    };
    // SAFETY: forwarded contract.
    unsafe { guarded(c, f, body) }
}

/// # Safety
/// As [`guarded`]; `state` NULL or live, `size` NULL or writable.
pub(crate) unsafe fn state_size(c: *mut c_void, f: impl Call, state: *mut c_void, size: *mut usize) -> Status {
    let body = |inst: &mut Instance| {
        // SAFETY: by the contract NULL or a live state of this FMU.
        let Some(b) = (unsafe { state_box(state) }) else {
            return inst.error("FMUstate is NULL or not a state of this FMU");
        };
        // SAFETY: by the contract `size` is NULL or writable.
        let Some(out) = (unsafe { out_value(size) }) else { return null_argument(inst, "size", 1) };
        *out = fmu_state::serialize(&b.run, inst.standard).len();
        Status::Ok
    };
    // SAFETY: forwarded contract.
    unsafe { guarded(c, f, body) }
}

/// # Safety
/// As [`guarded`]; `state` NULL or live, `out` NULL or room for `size` bytes.
pub(crate) unsafe fn serialize_state(c: *mut c_void, f: impl Call, state: *mut c_void, out: *mut u8, size: usize, size_call: &str) -> Status {
    let body = |inst: &mut Instance| {
        // SAFETY: by the contract NULL or a live state of this FMU.
        let Some(b) = (unsafe { state_box(state) }) else {
            return inst.error("FMUstate is NULL or not a state of this FMU");
        };
        let bytes = fmu_state::serialize(&b.run, inst.standard);
        if size < bytes.len() {
            return inst.error(format!("size = {size} is too small: the state needs {} bytes ({size_call})", bytes.len()));
        }
        // SAFETY: by the contract `out` has room for `size` bytes.
        let Some(out) = (unsafe { out_slice(out, bytes.len()) }) else {
            return null_argument(inst, "serializedState", size);
        };
        out.copy_from_slice(&bytes);
        Status::Ok
    };
    // SAFETY: forwarded contract.
    unsafe { guarded(c, f, body) }
}

/// # Safety
/// As [`guarded`]; `bytes` holds `size` bytes; `slot` NULL or writable,
/// `*slot` NULL or a live state.
pub(crate) unsafe fn deserialize_state(c: *mut c_void, f: impl Call, bytes: *const u8, size: usize, slot: *mut *mut c_void) -> Status {
    let body = |inst: &mut Instance| {
        // SAFETY: by the contract `bytes` holds `size` bytes.
        let Some(bytes) = (unsafe { in_slice(bytes, size) }) else {
            return null_argument(inst, "serializedState", size);
        };
        if slot.is_null() || !slot.is_aligned() {
            return inst.error("argument FMUstate is NULL");
        }
        let run = match inst.deserialize_state(bytes) {
            Ok(run) => run,
            Err(status) => return status,
        };
        // SAFETY: non-NULL and aligned; by the contract a writable pointer.
        let slot = unsafe { &mut *slot };
        if slot.is_null() {
            *slot = Box::into_raw(Box::new(StateBox::new(run))).cast();
            return Status::Ok;
        }
        // SAFETY: by the contract a live state of this FMU, to be reused.
        match unsafe { state_box(*slot) } {
            Some(b) => {
                b.run = run;
                Status::Ok
            }
            None => inst.error("*FMUstate is neither NULL nor a state of this FMU"),
        }
    };
    // SAFETY: forwarded contract.
    unsafe { guarded(c, f, body) }
}

// ---------------------------------------------------------------------------
// Model Exchange arrays: states, derivatives, event indicators, nominals.

/// A getter of an array of `n` Float64 values into `out`.
///
/// # Safety
/// As [`guarded`]; `out` NULL or room for `n` values.
pub(crate) unsafe fn get_array(
    c: *mut c_void,
    f: impl Call,
    out: *mut f64,
    n: usize,
    name: &'static str,
    get: fn(&mut Instance, &mut [f64]) -> Status,
) -> Status {
    let body = |inst: &mut Instance| {
        // SAFETY: by the contract `out` has room for `n` values.
        let Some(values) = (unsafe { out_slice(out, n) }) else { return null_argument(inst, name, n) };
        get(inst, values)
    };
    // SAFETY: forwarded contract.
    unsafe { guarded(c, f, body) }
}

/// fmiSetContinuousStates of every face: `x` holds `n` values.
///
/// # Safety
/// As [`guarded`]; `x` NULL or `n` values.
pub(crate) unsafe fn set_states(c: *mut c_void, f: impl Call, x: *const f64, n: usize) -> Status {
    let body = |inst: &mut Instance| {
        // SAFETY: by the contract `x` holds `n` values.
        let Some(x) = (unsafe { in_slice(x, n) }) else { return null_argument(inst, "x", n) };
        inst.set_continuous_states(x)
    };
    // SAFETY: forwarded contract.
    unsafe { guarded(c, f, body) }
}
