//! Corrupt, foreign and spliced FMU states are refused with fmi2Error, never
//! undefined behaviour; state pointers of other instances are handled.

#![allow(unused_imports)]

use super::harness::*;
use super::*;

// ---------------------------------------------------------------------------
// 4. Corrupt FMU states: fmi2Error, never undefined behaviour
// ---------------------------------------------------------------------------

/// An instance 1.234 s into the default run, and its serialized state.
pub(crate) fn running_instance() -> (Fmu, Vec<u8>) {
    let f = Fmu::new();
    f.init(Some(1e-8));
    assert_eq!(f.step(0.0, 1.234), OK);
    let bytes = f.state_bytes();
    (f, bytes)
}

pub(crate) fn xorshift(x: &mut u64) -> u64 {
    *x ^= *x << 13;
    *x ^= *x >> 7;
    *x ^= *x << 17;
    *x
}

#[test]
pub(crate) fn serialized_state_round_trips_and_refuses_every_corruption() {
    let (f, good) = running_instance();
    let outputs = f.outputs();
    assert_eq!(f.restore_bytes(good.as_ptr(), good.len()), OK);
    assert_eq!(f.outputs(), outputs);
    let refused = |bytes: &[u8], what: &str| {
        f.take_messages();
        let s = f.restore_bytes(bytes.as_ptr(), bytes.len());
        assert_eq!(s, ERROR, "{what}");
        let m = f.take_messages();
        assert!(m.len() == 1 && m[0].status == ERROR && m[0].text.starts_with("fmi2DeSerializeFMUstate"), "{what}: {m:?}");
        assert_eq!(f.outputs(), outputs, "{what}: the instance is untouched");
    };
    // Every truncation, and every single-byte change (the checksum sees it).
    for n in 0..good.len() {
        refused(&good[..n], &format!("truncated to {n} bytes"));
    }
    for i in 0..good.len() {
        let mut b = good.clone();
        b[i] ^= 0x5a;
        refused(&b, &format!("byte {i} changed"));
    }
    let mut longer = good.clone();
    longer.push(0);
    refused(&longer, "one byte too many");
    // Another format version (the one before this), re-sealed so that only
    // the version is wrong.
    let body = good[..good.len() - 8].to_vec();
    let version = u32::from_le_bytes(good[8..12].try_into().unwrap());
    let older = || {
        let mut b = body.clone();
        b[8..12].copy_from_slice(&(version - 1).to_le_bytes());
        harness::reseal(b)
    };
    refused(&older(), "the previous format version");
    let m = {
        let b = older();
        f.restore_bytes(b.as_ptr(), b.len());
        f.take_messages()
    };
    assert!(m[0].text.contains(&format!("version {}, this FMU reads version {version}", version - 1)), "{m:?}");
    // Random bytes of random lengths, and random bytes behind a valid header.
    let mut x = 0x9e37_79b9_7f4a_7c15u64;
    for _ in 0..3000 {
        let n = (xorshift(&mut x) % 2048) as usize;
        let mut b: Vec<u8> = (0..n).map(|_| xorshift(&mut x) as u8).collect();
        if n >= 20 && xorshift(&mut x).is_multiple_of(2) {
            b[..20].copy_from_slice(&good[..20]);
            b[12..20].copy_from_slice(&(n as u64).to_le_bytes());
        }
        refused(&b, "random bytes");
    }
    // Random corruption re-sealed: gets past the checksum, so every field
    // check behind it is exercised; refused or restored, never a crash.
    let (mut accepted, mut rejected) = (0, 0);
    for _ in 0..3000 {
        let mut b = body.clone();
        for _ in 0..1 + xorshift(&mut x) % 3 {
            let i = 20 + (xorshift(&mut x) as usize) % (b.len() - 20);
            b[i] = xorshift(&mut x) as u8;
        }
        let b = harness::reseal(b);
        match f.restore_bytes(b.as_ptr(), b.len()) {
            OK => {
                accepted += 1;
                // Whatever was accepted must be a state the FMU can work with.
                assert!(f.outputs().len() == outputs.len());
                assert_eq!(f.restore_bytes(good.as_ptr(), good.len()), OK);
            }
            ERROR => rejected += 1,
            s => panic!("status {s}"),
        }
    }
    eprintln!("re-sealed random corruption: {rejected} refused, {accepted} accepted (a changed value that is still valid)");
    assert!(harness::errors(&f.messages()).iter().all(|m| m.status == ERROR));
}

#[test]
pub(crate) fn deserialize_with_size_zero_null_or_huge_is_refused() {
    use super::harness::*;
    let (f, good) = running_instance();
    let mut s: fmi2FMUstate = std::ptr::null_mut();
    // SAFETY: each call passes a buffer of at least the size it says, or
    // NULL / an impossible size, which are what is tested.
    unsafe {
        assert_eq!(fmi2DeSerializeFMUstate(f.c, good.as_ptr().cast(), 0, &mut s), ERROR, "size 0");
        assert_eq!(fmi2DeSerializeFMUstate(f.c, std::ptr::null(), 0, &mut s), ERROR, "NULL, size 0");
        assert_eq!(fmi2DeSerializeFMUstate(f.c, std::ptr::null(), good.len(), &mut s), ERROR, "NULL, size n");
        assert_eq!(fmi2DeSerializeFMUstate(f.c, good.as_ptr().cast(), usize::MAX, &mut s), ERROR, "size usize::MAX");
        assert_eq!(fmi2DeSerializeFMUstate(f.c, good.as_ptr().cast(), isize::MAX as usize + 1, &mut s), ERROR, "size > isize::MAX");
        assert!(s.is_null());
        let mut size = 0usize;
        assert_eq!(fmi2GetFMUstate(f.c, &mut s), OK);
        assert_eq!(fmi2SerializedFMUstateSize(f.c, s, &mut size), OK);
        let mut buf = vec![0u8; size];
        assert_eq!(fmi2SerializeFMUstate(f.c, s, buf.as_mut_ptr().cast(), 0), ERROR, "size 0 buffer");
        assert_eq!(fmi2SerializeFMUstate(f.c, s, buf.as_mut_ptr().cast(), size - 1), ERROR, "one byte short");
        assert_eq!(fmi2FreeFMUstate(f.c, &mut s), OK);
    }
    let m = f.take_messages();
    assert_eq!(harness::errors(&m).len(), 7, "each refusal logged: {m:?}");
}

/// A state carries its own parameters (FMI: the complete FMU state). Into an
/// initialised instance, whose parameters are fixed, a state of another
/// parameter set is refused (issue 5): it cannot be this run's
/// continuation. Into a fresh instance it restores that run, k and all, and
/// continues exactly as the original would. A state whose simulation was
/// made with other parameters than its own parameter section (spliced,
/// re-sealed past the checksum) is refused everywhere.
#[test]
pub(crate) fn a_state_from_another_parameterisation_is_refused_once_initialised_and_a_spliced_one_always() {
    let other = Fmu::new();
    assert_eq!(other.set_real("k", 3.0), OK);
    other.init(Some(1e-8));
    assert_eq!(other.step(0.0, 1.234), OK);
    let theirs = other.state_bytes();
    let (mine, ours) = running_instance();
    let before = mine.outputs();
    mine.take_messages();
    assert_eq!(mine.restore_bytes(theirs.as_ptr(), theirs.len()), ERROR);
    let m = mine.take_messages();
    assert!(m.len() == 1 && m[0].text.contains("k = 3") && m[0].text.contains("k = 2.5"), "names k and both values: {m:?}");
    assert_eq!(mine.real("k"), 2.5, "nothing changed");
    assert_eq!(mine.outputs(), before, "nothing changed");
    let fresh = Fmu::new();
    assert_eq!(fresh.restore_bytes(theirs.as_ptr(), theirs.len()), OK, "a fresh instance takes the complete state");
    assert_eq!(fresh.real("k"), 3.0, "the state's parameters come with it");
    assert_eq!(fresh.step(1.234, 1.0), OK);
    assert_eq!(other.step(1.234, 1.0), OK);
    assert_eq!(fresh.outputs(), other.outputs(), "the restored run goes on as the original");
    // Spliced: our parameter section with their simulation. Both states
    // have the same layout; the parameter section precedes the simulation.
    assert_eq!(ours.len(), theirs.len());
    let k_bits = 3.0f64.to_le_bytes();
    let k_at = theirs.windows(8).position(|w| w == k_bits).expect("k in the state");
    let mut spliced = theirs[..theirs.len() - 8].to_vec();
    spliced[k_at..k_at + 8].copy_from_slice(&ours[k_at..k_at + 8]);
    let spliced = harness::reseal(spliced);
    mine.take_messages();
    assert_eq!(mine.restore_bytes(spliced.as_ptr(), spliced.len()), ERROR);
    let m = mine.take_messages();
    assert!(m.len() == 1 && m[0].text.contains("parameter k"), "names the parameter: {m:?}");
}

#[test]
pub(crate) fn fmu_state_pointers_of_another_instance_or_freed_ones_are_handled() {
    use super::harness::*;
    let (a, _) = running_instance();
    let (b, _) = running_instance();
    let mut s: fmi2FMUstate = std::ptr::null_mut();
    // SAFETY: live instances; `s` is one of this FMU's states until freed.
    unsafe {
        assert_eq!(fmi2GetFMUstate(a.c, &mut s), OK);
        assert_eq!(fmi2SetFMUstate(b.c, s), OK, "a state of the same FMU fits any instance");
        assert_eq!(a.outputs(), b.outputs());
        assert_eq!(fmi2FreeFMUstate(b.c, &mut s), OK);
        assert!(s.is_null(), "freeing clears the pointer");
        assert_eq!(fmi2FreeFMUstate(b.c, &mut s), OK, "freeing NULL is fine");
        assert_eq!(fmi2SetFMUstate(b.c, s), ERROR);
        let mut junk = [0u64; 64];
        let mut bogus: fmi2FMUstate = junk.as_mut_ptr().cast();
        assert_eq!(fmi2SetFMUstate(b.c, bogus), ERROR);
        assert_eq!(fmi2FreeFMUstate(b.c, &mut bogus), ERROR);
        let mut size = 0usize;
        assert_eq!(fmi2SerializedFMUstateSize(b.c, bogus, &mut size), ERROR);
    }
}
