//! Freeing a large part's caches off the thread that costed it.

use std::collections::HashMap;
use std::sync::RwLock;

/// Entries from which a cache is freed on a detached thread.
const DETACHED_FROM_ENTRIES: usize = 4096;

/// Drops `value`, holding `entries` cache entries, on a detached thread
/// when they are many: a large part's caches are hundreds of thousands of
/// small allocations (the 171-pair part of 4.3: about 55 ms of serial
/// `free`), which would otherwise delay its tables after its last pair.
pub(crate) fn drop_large<T: Send + 'static>(value: T, entries: usize) {
    if entries < DETACHED_FROM_ENTRIES {
        return;
    }
    // Should no thread start, `spawn` drops the closure, and `value` with it, here.
    let _ = std::thread::Builder::new()
        .name("spindle-free".into())
        .spawn(move || drop(value));
}

/// The map out of `lock` (empty after), poisoned or not.
pub(crate) fn take_map<K, V>(lock: &mut RwLock<HashMap<K, V>>) -> HashMap<K, V> {
    std::mem::take(lock.get_mut().unwrap_or_else(|e| e.into_inner()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::mpsc;
    use std::thread::ThreadId;
    use std::time::Duration;

    /// Reports the thread that drops it.
    struct Witness(mpsc::Sender<ThreadId>);

    impl Drop for Witness {
        fn drop(&mut self) {
            let _ = self.0.send(std::thread::current().id());
        }
    }

    #[test]
    fn a_small_cache_is_freed_here_and_a_large_one_elsewhere_but_freed() {
        let (tx, rx) = mpsc::channel();
        let here = std::thread::current().id();
        drop_large(Witness(tx.clone()), DETACHED_FROM_ENTRIES - 1);
        assert_eq!(rx.try_recv(), Ok(here));
        drop_large(Witness(tx), DETACHED_FROM_ENTRIES);
        let elsewhere = rx
            .recv_timeout(Duration::from_secs(10))
            .expect("the large value is dropped");
        assert_ne!(elsewhere, here);
    }

    #[test]
    fn taking_a_map_empties_the_lock() {
        let mut lock = RwLock::new(HashMap::from([(1, 2), (3, 4)]));
        assert_eq!(take_map(&mut lock).len(), 2);
        assert!(lock.read().unwrap().is_empty());
    }
}
