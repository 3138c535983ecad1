//! Which obstacles a computation depended on: while a [`crate::scene::Scene`]
//! records (it has shadow obstacles, see [`crate::scene::Scene::with_shadows`]),
//! every check marks the own obstacle that decided it and every shadow
//! obstacle (an obstacle of another variant) that would have changed it.
//! Recordings nest per thread (a cached task configuration's marks are
//! merged into the pair that reads it); a pair's planning has no nested
//! parallelism, so a thread's recording is one pair's.

use std::cell::RefCell;

/// Obstacles touched during a recording, by index (own: the part's, shadows: the scene's shadows).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Touched {
    /// Per own obstacle.
    pub own: Vec<bool>,
    /// Per shadow obstacle.
    pub shadows: Vec<bool>,
}

impl Touched {
    /// Marks everything in `other` here too.
    pub fn merge(&mut self, other: &Touched) {
        for (mine, theirs) in [(&mut self.own, &other.own), (&mut self.shadows, &other.shadows)] {
            if mine.len() < theirs.len() {
                mine.resize(theirs.len(), false);
            }
            for (m, t) in mine.iter_mut().zip(theirs) {
                *m |= *t;
            }
        }
    }
}

thread_local! {
    /// Open recordings of this thread: (scene address, marks).
    static STACK: RefCell<Vec<(usize, Touched)>> = const { RefCell::new(Vec::new()) };
}

/// Runs `f` recording the marks of scene `scene` (its address), starting
/// from `seed` (marks known to hold already: checks skip shadows marked);
/// the marks also go to the enclosing recording of the same scene.
pub(crate) fn record<R>(scene: usize, seed: Touched, f: impl FnOnce() -> R) -> (R, Touched) {
    STACK.with(|s| s.borrow_mut().push((scene, seed)));
    let out = f();
    let (_, touched) = STACK
        .with(|s| s.borrow_mut().pop())
        .expect("the recording pushed above");
    merge_into_open(scene, &touched);
    (out, touched)
}

/// Merges `touched` into the innermost open recording of `scene`, if any.
pub(crate) fn merge_into_open(scene: usize, touched: &Touched) {
    STACK.with(|s| {
        if let Some((owner, t)) = s.borrow_mut().last_mut() {
            if *owner == scene {
                t.merge(touched);
            }
        }
    });
}

/// Marks own obstacle `i` (`shadow = false`) or shadow `i` in the innermost recording of `scene`.
pub(crate) fn mark(scene: usize, shadow: bool, i: usize) {
    STACK.with(|s| {
        if let Some((owner, t)) = s.borrow_mut().last_mut() {
            if *owner == scene {
                let v = if shadow { &mut t.shadows } else { &mut t.own };
                if v.len() <= i {
                    v.resize(i + 1, false);
                }
                v[i] = true;
            }
        }
    });
}

/// Runs `f` on the innermost open recording of `scene` (`None` when there is none).
pub(crate) fn with_open<R>(scene: usize, f: impl FnOnce(Option<&mut Touched>) -> R) -> R {
    STACK.with(|s| {
        let mut stack = s.borrow_mut();
        match stack.last_mut() {
            Some((owner, t)) if *owner == scene => f(Some(t)),
            _ => f(None),
        }
    })
}
