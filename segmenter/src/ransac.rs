//! What the RANSAC loops (table, camera frame, primitives) share: scoring a draw only as far as
//! it can still beat the best so far.

/// How many of `0..n` pass `test`, when that beats `best` (the best draw's count so far; any
/// count does when there is none), or `None` as soon as it cannot: a RANSAC draw that cannot
/// beat the best stops being scored (the same best is found, with its full count).
pub fn count_beating(n: usize, best: Option<usize>, test: impl Fn(usize) -> bool) -> Option<usize> {
    let needed = best.map_or(0, |b| b + 1);
    let mut count = 0;
    let mut start = 0;
    while start < n {
        if count + (n - start) < needed {
            return None;
        }
        // Whether it can still beat is asked once a block: the loop over a block has no exit,
        // so the compiler can unroll and vectorise the test. The answer is the same: `None`
        // exactly when the full count falls short.
        let end = (start + COUNT_BLOCK).min(n);
        count += (start..end).filter(|&i| test(i)).count();
        start = end;
    }
    (count >= needed).then_some(count)
}

/// Draws tested between two looks at whether the count can still beat the best.
const COUNT_BLOCK: usize = 32;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_draw_is_counted_in_full_or_given_up_when_it_cannot_beat_the_best() {
        let even = |i: usize| i.is_multiple_of(2);
        assert_eq!(count_beating(10, None, even), Some(5));
        assert_eq!(count_beating(0, None, even), Some(0));
        assert_eq!(count_beating(10, Some(4), even), Some(5));
        assert_eq!(count_beating(10, Some(5), even), None);
        assert_eq!(count_beating(0, Some(0), even), None);
        // The test stops being asked once the count cannot reach.
        let asked = std::cell::Cell::new(0);
        let never = |_| {
            asked.set(asked.get() + 1);
            false
        };
        assert_eq!(count_beating(100, Some(59), never), None);
        // 41 misses already rule it out; the block under way is finished.
        assert!(
            (41..41 + COUNT_BLOCK).contains(&asked.get()),
            "{}",
            asked.get()
        );
    }
}
