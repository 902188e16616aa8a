//! `Mt19937`: numpy's legacy `RandomState` generator, for CrowdNav-compatible scenarios.
//!
//! - `seed(s)` is MT19937's `init_genrand(s)` (32-bit seed).
//! - `random()` (numpy `random_sample`) takes two consecutive 32-bit draws `a`, `b` and returns
//!   `((a >> 5)·2^26 + (b >> 6)) / 2^53`, a double in [0, 1) with 53 random bits.
//! - `choice(n)` / `randint(0, n)`: rejection on single 32-bit draws masked to the next power
//!   of two minus one, until the value is ≤ n − 1.
//! - `uniform(lo, hi)` is `lo + (hi − lo)·random()`.
//!
//! With these, herd's scenarios are CrowdNav's, bit for bit.

const N: usize = 624;
const M: usize = 397;
const MATRIX_A: u32 = 0x9908_b0df;
const UPPER_MASK: u32 = 0x8000_0000;
const LOWER_MASK: u32 = 0x7fff_ffff;

/// The Mersenne Twister MT19937 with numpy's legacy conversions.
#[derive(Clone)]
pub struct Mt19937 {
    mt: [u32; N],
    mti: usize,
}

impl std::fmt::Debug for Mt19937 {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Mt19937").field("mti", &self.mti).finish()
    }
}

impl Mt19937 {
    /// `np.random.seed(seed)`.
    pub fn new(seed: u32) -> Self {
        let mut mt = [0u32; N];
        mt[0] = seed;
        for i in 1..N {
            mt[i] = 1_812_433_253u32
                .wrapping_mul(mt[i - 1] ^ (mt[i - 1] >> 30))
                .wrapping_add(i as u32);
        }
        Mt19937 { mt, mti: N }
    }

    fn generate(&mut self) {
        let mag01 = [0u32, MATRIX_A];
        for kk in 0..N {
            let y = (self.mt[kk] & UPPER_MASK) | (self.mt[(kk + 1) % N] & LOWER_MASK);
            self.mt[kk] = self.mt[(kk + M) % N] ^ (y >> 1) ^ mag01[(y & 1) as usize];
        }
        self.mti = 0;
    }

    /// One 32-bit draw (`genrand_int32`).
    pub fn next_u32(&mut self) -> u32 {
        if self.mti >= N {
            self.generate();
        }
        let mut y = self.mt[self.mti];
        self.mti += 1;
        y ^= y >> 11;
        y ^= (y << 7) & 0x9d2c_5680;
        y ^= (y << 15) & 0xefc6_0000;
        y ^= y >> 18;
        y
    }

    /// `np.random.random()`: a double in [0, 1).
    pub fn random(&mut self) -> f64 {
        let a = self.next_u32() >> 5;
        let b = self.next_u32() >> 6;
        (a as f64 * 67_108_864.0 + b as f64) / 9_007_199_254_740_992.0
    }

    /// `np.random.uniform(low, high)`.
    pub fn uniform(&mut self, low: f64, high: f64) -> f64 {
        let range = high - low;
        low + range * self.random()
    }

    /// `np.random.choice(n)`: an index in `0..n` (n ≥ 1), by masked rejection.
    pub fn choice(&mut self, n: u32) -> u32 {
        assert!(n >= 1, "choice from an empty range");
        let max = n - 1;
        if max == 0 {
            return 0;
        }
        let mut mask = max;
        mask |= mask >> 1;
        mask |= mask >> 2;
        mask |= mask >> 4;
        mask |= mask >> 8;
        mask |= mask >> 16;
        loop {
            let v = self.next_u32() & mask;
            if v <= max {
                return v;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_the_reference_mt19937_stream() {
        // The first outputs of init_genrand(5489), MT19937's reference seed.
        let mut r = Mt19937::new(5489);
        let first: Vec<u32> = (0..3).map(|_| r.next_u32()).collect();
        assert_eq!(first, vec![3_499_211_612, 581_869_302, 3_890_346_734]);
    }

    #[test]
    fn random_is_in_unit_interval_and_choice_in_range() {
        let mut r = Mt19937::new(1000);
        for _ in 0..1000 {
            let x = r.random();
            assert!((0.0..1.0).contains(&x));
            assert!(r.choice(5) < 5);
        }
        assert_eq!(r.choice(1), 0);
    }

    #[test]
    fn matches_numpy_legacy_random_state() {
        // numpy 2.4: seed(0); random(); choice(5); choice(7); uniform(0.5, 1.5).
        let mut r = Mt19937::new(0);
        assert_eq!(r.random(), 0.5488135039273248);
        assert_eq!(r.choice(5), 0);
        assert_eq!(r.choice(7), 3);
        assert_eq!(r.uniform(0.5, 1.5), 1.357945617622757);
        assert_eq!(Mt19937::new(1000).random(), 0.6535895854646095);
    }
}
