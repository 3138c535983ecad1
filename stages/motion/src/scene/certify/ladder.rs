//! The ladder of hit tests that bounds the hulls' clearance from below.

/// Levels of a ladder: `top / 2^k` for k = 0..LEVELS.
pub(super) const LEVELS: u8 = 15;

/// The largest of the distances `top / 2^k` (k = 0..LEVELS) at which `hits`
/// (a hit test with the margin widened by it, monotone in it) is false: a
/// lower bound on the clearance; 0 when even the smallest hits. A search
/// from `hint`, the level found at the previous configuration (it moved
/// little, so two tests usually settle it), galloping away from it, then
/// bisecting; `hint` becomes the level found. Levels above the smallest
/// one at or over `cap` are not told apart (the caller needs no bound
/// above `cap`): that level is returned when it is free.
pub(super) fn ladder(top: f64, hint: &mut u8, cap: f64, hits: impl Fn(f64) -> bool) -> f64 {
    let levels = i32::from(LEVELS);
    let test = |k: i32| hits(top / f64::powi(2.0, k));
    // Levels below `floor` count as hit: they are all over `cap`.
    let floor = (0..levels).rev().find(|&k| top / f64::powi(2.0, k) >= cap).unwrap_or(0);
    let h = i32::from(*hint).clamp(floor, levels - 1);
    // Invariant: levels below `lo` hit; level `hi` (or none) is free.
    let (mut lo, mut hi);
    let mut step = 1;
    if test(h) {
        lo = h + 1;
        hi = levels;
        while lo + step - 1 < levels {
            let k = lo + step - 1;
            if !test(k) {
                hi = k;
                break;
            }
            lo = k + 1;
            step *= 2;
        }
    } else {
        hi = h;
        lo = floor;
        while hi - step >= floor {
            let k = hi - step;
            if test(k) {
                lo = k + 1;
                break;
            }
            hi = k;
            step *= 2;
        }
    }
    while lo < hi {
        let k = (lo + hi) / 2;
        if test(k) {
            lo = k + 1;
        } else {
            hi = k;
        }
    }
    *hint = hi.min(levels - 1) as u8;
    if hi == levels {
        0.0
    } else {
        top / f64::powi(2.0, hi)
    }
}
