//! No heap allocation in the steady-state step (issue 6): a counting global
//! allocator around `Simulation::advance` over 1 ms communication steps,
//! after the first few, in every load case and law variant, at both pairs'
//! tolerances, events (branch switches, brake hold, lift-off) included.
//!
//! The counter is per thread, so the test harness's own allocations on other
//! threads do not count.

use movable_bridge_powertrain::model::params::{BrakeLaw, DriveLaw, LoadCase, Parameters};
use movable_bridge_powertrain::{Event, Inputs, Simulation};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    static ALLOCS: Cell<u64> = const { Cell::new(0) };
}

fn count() {
    // try_with: a thread being torn down has no counter any more.
    let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> u64 {
    ALLOCS.with(|c| c.get())
}

fn variants() -> Vec<(&'static str, Parameters)> {
    let d = Parameters::default();
    let mut constant_brake = Parameters { load_case: LoadCase::BrakingAtFullSpeed, ..d };
    constant_brake.brake.law = BrakeLaw::Constant;
    let mut soft_brake = Parameters { load_case: LoadCase::BrakingAtFullSpeed, ..d };
    soft_brake.brake.c1 = 0.05;
    soft_brake.brake.c2 = 0.05;
    vec![
        ("opening, constant", d),
        ("opening, squirrel cage", Parameters { drive: DriveLaw::SquirrelCage, ..d }),
        ("opening, slip ring", Parameters { drive: DriveLaw::SlipRing, ..d }),
        ("opening, on supports", Parameters { preloaded: false, ..d }),
        ("accelerating", Parameters { load_case: LoadCase::AcceleratingAtSpeed, ..d }),
        ("braking, constant", constant_brake),
        ("braking, smoothed", Parameters { load_case: LoadCase::BrakingAtFullSpeed, ..d }),
        ("braking, smoothed c = 0.05", soft_brake),
    ]
}

#[test]
fn advance_in_1_ms_steps_does_not_allocate() {
    for (what, p) in variants() {
        for tol in [1e-6, 1e-10] {
            let mut s = Simulation::new(p, 0.0, Some(tol), Inputs::default()).expect("valid");
            let mut events = 0usize;
            let mut on_event = |e: &Event| {
                // Formatting an event would allocate; only look at it.
                std::hint::black_box(e);
                events += 1;
            };
            // The first few steps may set things up.
            for i in 1..=5 {
                s.advance(i as f64 * 1e-3, &mut on_event).expect("advance");
            }
            let before = allocations();
            for i in 6..=10_000 {
                s.advance(i as f64 * 1e-3, &mut on_event).expect("advance");
                std::hint::black_box(s.outputs());
            }
            let n = allocations() - before;
            assert_eq!(n, 0, "{what} at {tol:e} ({}): {n} allocations in 9995 steps of 1 ms", s.method());
            eprintln!("{what} at {tol:e}: no allocation in 9995 steps, {events} events");
        }
    }
}

#[test]
fn input_changes_and_the_emergency_stop_do_not_allocate() {
    let p = Parameters { drive: DriveLaw::External, ..Parameters::default() };
    let mut s = Simulation::new(p, 0.0, None, Inputs { drive_torque: 15.0, ..Inputs::default() }).expect("valid");
    for i in 1..=5 {
        s.advance(i as f64 * 1e-3, &mut |_| {}).expect("advance");
    }
    let before = allocations();
    for i in 6..=6000 {
        // A changing drive and load every step, then the emergency stop.
        let inputs = Inputs {
            emergency_stop: i >= 3000,
            drive_torque: 15.0 + (i as f64 * 1e-3).sin(),
            load_torque: 0.1 * (i % 7) as f64,
        };
        s.set_inputs(inputs);
        s.advance(i as f64 * 1e-3, &mut |e| {
            std::hint::black_box(e);
        })
        .expect("advance");
    }
    assert_eq!(allocations() - before, 0);
}

#[test]
fn the_counter_sees_allocations() {
    let before = allocations();
    let v: Vec<u64> = std::hint::black_box(vec![1, 2, 3]);
    assert_eq!(v.len(), 3);
    assert!(allocations() > before, "the counting allocator is in place");
}
