//! The tick allocates nothing (issue 16): a counting global allocator (per thread, so the
//! other tests of this binary do not count) around `sense` → `apply` → `advance` of EMS-MG
//! with wind, turbulence and irregularity on, in the sampled loop (held command) and in the
//! paper loop, keeping every row (preallocated) or only the last one (a streamed run).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use maglev_plant::{Plant, Retention};
use maglev_scenario::{LoopForm, Scenario};
use maglev_shared::CommandSample;

struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

// SAFETY: forwards every call to `System`; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        // SAFETY: the caller's contract is passed on unchanged.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: as above.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        // SAFETY: as above.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> u64 {
    ALLOCATIONS.with(Cell::get)
}

/// Allocations during `ticks` ticks after the first one (the first may size lazily).
fn allocations_in_ticks(loop_form: LoopForm, retention: Retention, ticks: u32) -> (u64, u32) {
    let mut s = Scenario::default();
    s.controller.loop_form = loop_form;
    s.wind.enabled = true;
    s.wind.turbulence = true;
    s.irregularity.enabled = true;
    let mut plant = Plant::from_scenario(s).expect("the default scenario is valid");
    plant.set_retention(retention);
    let mut cmd = CommandSample::zeroed(plant.magnet_count() as u32);
    for (v, b) in cmd.voltage_v.iter_mut().zip(plant.bias_voltages_v()) {
        *v = *b as f32;
    }
    let mut tick = |plant: &mut Plant| {
        let sample = plant.sense();
        cmd.tick = sample.tick;
        plant.apply(&cmd);
        plant.advance().expect("the run is not over")
    };
    tick(&mut plant);
    let before = allocations();
    let mut done = 0;
    for _ in 0..ticks {
        let r = tick(&mut plant);
        done += 1;
        assert!(
            r.events.is_empty(),
            "an event at tick {}: {:?}",
            r.tick,
            r.events
        );
        if r.finished {
            break;
        }
    }
    (allocations() - before, done)
}

#[test]
fn the_counter_sees_an_allocation() {
    let before = allocations();
    let v = std::hint::black_box(vec![1u8; 10]);
    assert!(allocations() > before, "{v:?} not counted");
}

#[test]
fn sampled_loop_tick_allocates_nothing() {
    // The held bias voltages are open loop (the car reaches contact near tick 1 170): 1 100
    // ticks, across spans and past the wind chunk's first refill (tick 1 024).
    for retention in [Retention::All, Retention::LastRow] {
        let (n, done) = allocations_in_ticks(LoopForm::Sampled, retention.clone(), 1100);
        assert_eq!(done, 1100);
        assert_eq!(n, 0, "{n} allocations in {done} ticks ({retention:?})");
    }
}

#[test]
fn paper_loop_tick_allocates_nothing() {
    // 3 000 ticks: five spans, the wind chunk refilled twice.
    for retention in [Retention::All, Retention::LastRow] {
        let (n, done) = allocations_in_ticks(LoopForm::Paper, retention.clone(), 3000);
        assert_eq!(done, 3000);
        assert_eq!(n, 0, "{n} allocations in {done} ticks ({retention:?})");
    }
}
