//! Pairing a stage's two inputs by seq: the first input of a seq waits for the second of the
//! same seq, and is given up once a later seq of the second shows that one was overwritten, or
//! after a patience.

use std::collections::BTreeMap;
use std::time::Instant;

/// Second inputs kept at most: in lockstep one or two wait; a first input more than this many
/// seqs late has lost its pair anyway.
pub const HELD: usize = 8;

/// First inputs waiting for their pair, and second inputs waiting to be used.
pub struct Pairs<A, B> {
    waiting: BTreeMap<u64, (A, Instant)>,
    held: BTreeMap<u64, B>,
}

impl<A, B> Default for Pairs<A, B> {
    fn default() -> Self {
        Self {
            waiting: BTreeMap::new(),
            held: BTreeMap::new(),
        }
    }
}

/// What became of a first input.
pub enum Paired<'p, A, B> {
    Ready(u64, A, &'p B),
    /// Its second input will not come (a later one came, or the patience ran out).
    Lost(u64),
}

impl<A, B> Pairs<A, B> {
    /// A first input, waiting until `deadline` at most.
    pub fn first(&mut self, seq: u64, a: A, deadline: Instant) {
        self.waiting.insert(seq, (a, deadline));
    }

    /// A second input; the oldest goes beyond [`HELD`] (a first input that stopped coming — its
    /// stage restarting — must not make these pile up: a segments message is megabytes).
    pub fn second(&mut self, seq: u64, b: B) {
        self.held.insert(seq, b);
        while self.held.len() > HELD {
            self.held.pop_first();
        }
    }

    /// Hands every first input that is paired or lost now to `each`, in seq order; a second
    /// input is kept until a first input of a later seq is paired.
    pub fn settle<E>(
        &mut self,
        now: Instant,
        mut each: impl FnMut(Paired<'_, A, B>) -> Result<(), E>,
    ) -> Result<(), E> {
        let seqs: Vec<u64> = self.waiting.keys().copied().collect();
        for seq in seqs {
            let newest_second = self.held.keys().next_back().copied();
            if self.held.contains_key(&seq) {
                let (a, _) = self.waiting.remove(&seq).expect("listed above");
                each(Paired::Ready(seq, a, &self.held[&seq]))?;
                self.held.retain(|&k, _| k > seq);
            } else if newest_second.is_some_and(|k| k > seq) || self.waiting[&seq].1 <= now {
                self.waiting.remove(&seq);
                each(Paired::Lost(seq))?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    fn settle(p: &mut Pairs<&'static str, u32>, now: Instant) -> Vec<String> {
        let mut got = Vec::new();
        p.settle::<()>(now, |r| {
            got.push(match r {
                Paired::Ready(seq, a, b) => format!("{seq} {a} {b}"),
                Paired::Lost(seq) => format!("{seq} lost"),
            });
            Ok(())
        })
        .unwrap();
        got
    }

    #[test]
    fn inputs_pair_by_seq_whichever_comes_first() {
        let now = Instant::now();
        let later = now + Duration::from_secs(2);
        let mut p = Pairs::default();
        p.second(1, 10);
        p.first(1, "a", later);
        assert_eq!(settle(&mut p, now), ["1 a 10"]);
        p.first(2, "b", later);
        assert!(settle(&mut p, now).is_empty(), "waits for its pair");
        p.second(2, 20);
        assert_eq!(settle(&mut p, now), ["2 b 20"]);
    }

    #[test]
    fn a_first_input_is_given_up_when_a_later_second_or_the_patience_says_so() {
        let now = Instant::now();
        let later = now + Duration::from_secs(2);
        let mut p = Pairs::default();
        p.first(3, "c", later);
        p.second(4, 40);
        assert_eq!(settle(&mut p, now), ["3 lost"], "4 came: 3 was overwritten");
        p.first(4, "d", later);
        assert_eq!(settle(&mut p, now), ["4 d 40"]);
        p.first(5, "e", later);
        assert!(settle(&mut p, now).is_empty());
        assert_eq!(settle(&mut p, later), ["5 lost"], "out of patience");
    }

    #[test]
    fn second_inputs_without_a_first_do_not_pile_up() {
        let mut p = Pairs::<&str, u64>::default();
        for seq in 0..1000 {
            p.second(seq, seq);
        }
        assert_eq!(p.held.len(), HELD);
        assert_eq!(p.held.keys().next(), Some(&(1000 - HELD as u64)));
    }
}
