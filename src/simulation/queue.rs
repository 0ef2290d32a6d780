//! The events not yet reported: those located outside `advance` (an input
//! change, the start of a run), kept until the next `advance` reports them,
//! and those `advance` finds on its way (cycles, motor overloads), kept
//! until its next mode change or its end. Nothing is dropped: past its
//! fixed slots the queue grows, which only many input changes between two
//! steps can need, so the hot path never allocates.

use super::Event;

/// Fixed slots: one instant's settle limit of mode changes plus the
/// emergency stop, what one input change can queue.
const SLOTS: usize = super::engine::SETTLE_LIMIT + 1;

#[derive(Clone, Debug, Default, PartialEq)]
pub(super) struct EventQueue {
    /// Filled from the front, so the events are a prefix.
    slots: [Option<Event>; SLOTS],
    /// Used only when every slot is taken; empty (no allocation) otherwise.
    overflow: Vec<Event>,
}

impl EventQueue {
    pub(super) fn push(&mut self, e: Event) {
        match self.slots.iter_mut().find(|q| q.is_none()) {
            Some(slot) => *slot = Some(e),
            None => self.overflow.push(e),
        }
    }

    /// Reports every queued event, oldest first, and empties the queue.
    pub(super) fn drain(&mut self, on_event: &mut dyn FnMut(&Event)) {
        // An empty first slot means nothing to report. (Every `advance` calls
        // this; walking all slots was a third of the cost of a communication
        // step inside an integration step.)
        if self.slots[0].is_none() {
            debug_assert!(self.is_empty());
            return;
        }
        for slot in self.slots.iter_mut() {
            if let Some(e) = slot.take() {
                on_event(&e);
            }
        }
        for e in self.overflow.drain(..) {
            on_event(&e);
        }
    }

    fn is_empty(&self) -> bool {
        self.slots.iter().all(Option::is_none) && self.overflow.is_empty()
    }

    /// The queued events, oldest first.
    pub(super) fn iter(&self) -> impl Iterator<Item = &Event> {
        self.slots.iter().flatten().chain(self.overflow.iter())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_full_queue_grows_and_reports_everything_in_order() {
        let mut q = EventQueue::default();
        for i in 0..3 * SLOTS {
            q.push(Event::LiftOff { t: i as f64 });
        }
        assert_eq!(q.iter().count(), 3 * SLOTS);
        let mut seen = Vec::new();
        q.drain(&mut |e| seen.push(*e));
        let times: Vec<f64> = seen.iter().map(|e| if let Event::LiftOff { t } = e { *t } else { -1.0 }).collect();
        assert_eq!(times, (0..3 * SLOTS).map(|i| i as f64).collect::<Vec<_>>());
        assert!(q.is_empty());
    }
}
