//! What the RANSAC loops (table, camera frame, primitives) share: scoring a draw only as far as
//! it can still beat the best so far.

/// How many of `0..n` pass `test`, or `None` as soon as fewer than `needed` can: a RANSAC
/// draw that cannot beat the best so far stops being scored (the same best is found, with its
/// full count).
pub fn count_reaching(n: usize, needed: usize, test: impl Fn(usize) -> bool) -> Option<usize> {
    let mut count = 0;
    for i in 0..n {
        if count + (n - i) < needed {
            return None;
        }
        count += test(i) as usize;
    }
    (count >= needed).then_some(count)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_draw_is_counted_in_full_or_given_up_when_it_cannot_reach() {
        let even = |i: usize| i.is_multiple_of(2);
        assert_eq!(count_reaching(10, 0, even), Some(5));
        assert_eq!(count_reaching(10, 5, even), Some(5));
        assert_eq!(count_reaching(10, 6, even), None);
        assert_eq!(count_reaching(0, 1, even), None);
        // The test stops being asked once the count cannot reach.
        let asked = std::cell::Cell::new(0);
        let never = |_| {
            asked.set(asked.get() + 1);
            false
        };
        assert_eq!(count_reaching(100, 60, never), None);
        assert_eq!(asked.get(), 41);
    }
}
