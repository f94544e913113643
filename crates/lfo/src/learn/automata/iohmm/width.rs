//! A number of hidden states fixed at compile time for the hot loops.

use super::model::MAX_STATES;

/// A number of hidden states known at compile time ([`Fixed`], so the `K x K` loops unroll) or
/// only at run time ([`Dynamic`]).
pub(crate) trait Width: Copy {
    /// A belief vector on the stack: exactly `K` entries when `K` is fixed (so a step zeroes
    /// no more than it uses), [`MAX_STATES`] otherwise.
    type Buf: Copy + AsRef<[f64]> + AsMut<[f64]>;
    fn get(self) -> usize;
    fn zeros(self) -> Self::Buf;
}

#[derive(Clone, Copy)]
pub(crate) struct Fixed<const K: usize>;

impl<const K: usize> Width for Fixed<K> {
    type Buf = [f64; K];
    #[inline(always)]
    fn get(self) -> usize {
        K
    }
    #[inline(always)]
    fn zeros(self) -> [f64; K] {
        [0.0; K]
    }
}

#[derive(Clone, Copy)]
pub(crate) struct Dynamic(pub usize);

impl Width for Dynamic {
    type Buf = [f64; MAX_STATES];
    #[inline(always)]
    fn get(self) -> usize {
        self.0
    }
    #[inline(always)]
    fn zeros(self) -> [f64; MAX_STATES] {
        [0.0; MAX_STATES]
    }
}

/// Runs `$body` with `$w` a [`Width`] of `$k` states: a compile-time one up to 8.
macro_rules! with_width {
    ($k:expr, |$w:ident| $body:expr) => {
        match $k {
            1 => {
                let $w = $crate::learn::automata::iohmm::width::Fixed::<1>;
                $body
            }
            2 => {
                let $w = $crate::learn::automata::iohmm::width::Fixed::<2>;
                $body
            }
            3 => {
                let $w = $crate::learn::automata::iohmm::width::Fixed::<3>;
                $body
            }
            4 => {
                let $w = $crate::learn::automata::iohmm::width::Fixed::<4>;
                $body
            }
            5 => {
                let $w = $crate::learn::automata::iohmm::width::Fixed::<5>;
                $body
            }
            6 => {
                let $w = $crate::learn::automata::iohmm::width::Fixed::<6>;
                $body
            }
            7 => {
                let $w = $crate::learn::automata::iohmm::width::Fixed::<7>;
                $body
            }
            8 => {
                let $w = $crate::learn::automata::iohmm::width::Fixed::<8>;
                $body
            }
            k => {
                let $w = $crate::learn::automata::iohmm::width::Dynamic(k);
                $body
            }
        }
    };
}

/// The biased exponent of a positive normal `f64` (`1..=2046`); 0 for zero and subnormals, 2047
/// for infinities and NaN.
#[inline(always)]
pub(crate) fn biased_exponent(v: f64) -> u64 {
    (v.to_bits() >> 52) & 0x7ff
}

/// `2^(1023 - e)` for a biased exponent `e` in `1..=2046`: multiplying by it brings a number of
/// exponent `e` into `[1, 2)` exactly.
#[inline(always)]
pub(crate) fn inverse_power(e: u64) -> f64 {
    f64::from_bits((2046 - e) << 52)
}

/// The sum of a short slice in four independent lanes, `(l0 + l1) + (l2 + l3)`: a sequential sum
/// is one chain of dependent additions, the longest path of a forward step at `K = 8`.
#[inline(always)]
pub(crate) fn lane_sum(v: &[f64]) -> f64 {
    let mut lanes = [0.0f64; 4];
    let mut chunks = v.chunks_exact(4);
    for c in &mut chunks {
        for i in 0..4 {
            lanes[i] += c[i];
        }
    }
    for (i, &x) in chunks.remainder().iter().enumerate() {
        lanes[i] += x;
    }
    (lanes[0] + lanes[1]) + (lanes[2] + lanes[3])
}

/// The forward step's product `next(t) = sum_s belief(s) m(s, t)` for a `K x K` step matrix `m`,
/// each `next(t)` summed over `s` from the first state: the one product of every forward pass
/// (scoring, the per-step likelihoods, EM), so that they agree to the bit.
#[inline(always)]
pub(crate) fn forward_product<W: Width>(w: W, belief: &[f64], m: &[f64]) -> W::Buf {
    let k = w.get();
    let mut next_buf = w.zeros();
    let next = next_buf.as_mut();
    for s in 0..k {
        let b = belief[s];
        let row = &m[s * k..][..k];
        for t in 0..k {
            next[t] += b * row[t];
        }
    }
    next_buf
}
