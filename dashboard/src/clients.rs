//! The cap on pages (WebSocket clients). Each page costs the dashboard a task, a
//! serialisation-free copy of every frame and a socket's writes: 200 pages took 60 % of a
//! core and, on a vehicle computer, raised a co-located run's stale commands. Past the cap
//! a new page is refused with 503 and a line that says why; the pages open go on.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

/// The default of `--max-clients`: a control room's worth of pages.
pub const DEFAULT_MAX: usize = 16;
/// The most `--max-clients` takes.
pub const MOST: usize = 1024;

#[derive(Clone, Debug)]
pub struct Clients {
    open: Arc<AtomicUsize>,
    max: usize,
}

/// A page's place: given back when dropped (the page's task ended).
#[derive(Debug)]
pub struct Seat(Arc<AtomicUsize>);

impl Drop for Seat {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::AcqRel);
    }
}

impl Clients {
    pub fn new(max: usize) -> Self {
        Self {
            open: Arc::default(),
            max,
        }
    }

    pub fn max(&self) -> usize {
        self.max
    }

    /// A seat, or `None` if `max` pages are open.
    pub fn enter(&self) -> Option<Seat> {
        self.open
            .fetch_update(Ordering::AcqRel, Ordering::Acquire, |n| {
                (n < self.max).then_some(n + 1)
            })
            .ok()
            .map(|_| Seat(self.open.clone()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seats_are_counted_and_given_back() {
        let c = Clients::new(2);
        let (a, b) = (c.enter().unwrap(), c.enter().unwrap());
        assert!(c.enter().is_none());
        drop(a);
        let _c = c.enter().expect("a seat given back is taken again");
        assert!(c.enter().is_none());
        drop(b);
    }
}
