//! A number of hidden states fixed at compile time for the hot loops.

/// A number of hidden states known at compile time ([`Fixed`], so the `K x K` loops unroll) or
/// only at run time ([`Dynamic`]).
pub(crate) trait Width: Copy {
    fn get(self) -> usize;
}

#[derive(Clone, Copy)]
pub(crate) struct Fixed<const K: usize>;

impl<const K: usize> Width for Fixed<K> {
    #[inline(always)]
    fn get(self) -> usize {
        K
    }
}

#[derive(Clone, Copy)]
pub(crate) struct Dynamic(pub usize);

impl Width for Dynamic {
    #[inline(always)]
    fn get(self) -> usize {
        self.0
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
