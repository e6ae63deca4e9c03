//! The controller's step allocates nothing but its output while no contact is predicted: the
//! SQP works in the engine's workspace (`mpc/workspace.rs`), and so do the sub-stepped check
//! and the mitigation decision. (A predicted contact allocates its contact region.)
//!
//! A global allocator counting the allocations of this thread; its own test binary, so that
//! nothing else is counted.

use ecam_core::model::ModelKind;
use ecam_core::mpc::Mode;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

#[derive(Debug)]
struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn count() {
    // (no count while the thread is being torn down)
    let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
}

// SAFETY: every call is forwarded to the system allocator with the caller's arguments.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(p, l, size) }
    }
}

#[global_allocator]
static COUNTING: Counting = Counting;

fn allocations() -> usize {
    ALLOCATIONS.with(Cell::get)
}

/// Straight roads (lines and corners) and polyline roads (the merge's ramp, the curved road),
/// both models, 20 steps each: every warm step without a predicted contact makes exactly one
/// allocation, its output's predicted next state.
#[test]
fn a_warm_step_without_a_predicted_contact_allocates_only_its_output() {
    let mut checked = 0;
    for file in [
        "networks/highway-2lane/scenario-3.toml",
        "networks/two-lane-two-way/scenario-8.toml",
        "networks/highway-merge/scenario-2.toml",
        "networks/curved-road/scenario-7.toml",
    ] {
        for model in [ModelKind::Unicycle, ModelKind::Bicycle] {
            let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(file);
            let case = ecam_core::scenario::load(&path).expect("scenario").remove(0).with_model(model);
            let mut ctrl = case.controller().expect("controller");
            let (mut x, mut obstacles) = (case.ego_state(), case.obstacles());
            let dt = case.mpc_settings().dt;
            for k in 0..20 {
                let before = allocations();
                let out = ctrl.step(&x, &obstacles).expect("step");
                let made = allocations() - before;
                if k > 0 && out.contact.is_none() && out.mode == Mode::Avoid {
                    assert_eq!(made, 1, "{file} {model} step {k}: {made} allocations");
                    checked += 1;
                }
                x = out.next_state;
                obstacles.iter_mut().for_each(|o| o.advance(dt, 10));
            }
        }
    }
    assert!(checked >= 100, "only {checked} warm steps without a predicted contact");
}
