//! Seeded, portable random streams.
//!
//! Every random draw in rcal comes from a [`ChaCha8Rng`] built from a caller-given `u64` seed.
//! ChaCha is specified independently of the platform, so the same seed gives the same numbers on
//! any machine. Parallel work never shares a generator: each unit of work (a Garnet, a dataset,
//! a run) derives its own stream with [`stream`] from the seed and its coordinates, so results
//! do not depend on the number of threads or on scheduling.
//!
//! Normal draws come from [`PortableNormal`], a ziggurat built only on correctly rounded IEEE
//! operations and the pure-Rust `libm`, so they too are the same on every machine.
//!
//! ## References
//! - G. Marsaglia, W. W. Tsang. The ziggurat method for generating random variables. *Journal of
//!   Statistical Software* 5(8), 2000.
//! - J. A. Doornik. An improved ziggurat method to generate normal random samples. Technical
//!   report, University of Oxford, 2005.
//! - G. Marsaglia. Generating a variable from the tail of the normal distribution.
//!   *Technometrics* 6(1), 1964.

use rand::SeedableRng;
pub use rand_chacha::ChaCha8Rng;

/// The generator used throughout rcal.
pub type Rng = ChaCha8Rng;

/// A generator seeded by `seed` alone.
pub fn seeded(seed: u64) -> Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// The stream of the unit of work at `coordinates` under `seed`.
///
/// The 256-bit ChaCha key is a hash (SplitMix64 chained over the seed and each coordinate) of the
/// inputs, so distinct coordinates give unrelated streams and the result is a pure function of
/// `(seed, coordinates)`.
pub fn stream(seed: u64, coordinates: &[u64]) -> Rng {
    let mut state = splitmix(seed ^ 0x5243_414c_5f52_4e47); // "RCAL_RNG"
    for &c in coordinates {
        state = splitmix(state ^ splitmix(c.wrapping_add(0x9e37_79b9_7f4a_7c15)));
    }
    let mut key = [0u8; 32];
    for chunk in key.chunks_mut(8) {
        state = splitmix(state);
        chunk.copy_from_slice(&state.to_le_bytes());
    }
    ChaCha8Rng::from_seed(key)
}

/// A uniform `f64` in `[0, 1)` from the top 53 bits of one `u64` (the same on every platform).
pub fn unit_f64<R: rand::RngCore + ?Sized>(rng: &mut R) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// A uniform `f64` in the open interval `(0, 1)`: `(k + 0.5) 2^-53` for the top 53 bits `k`.
pub fn open01_f64<R: rand::RngCore + ?Sized>(rng: &mut R) -> f64 {
    ((rng.next_u64() >> 11) as f64 + 0.5) * (1.0 / (1u64 << 53) as f64)
}

/// Standard normal draws that are bit-for-bit the same on every platform.
///
/// The ziggurat method with 128 layers, in Doornik's form (ZIGNOR). One attempt draws one `u64`:
/// its top 53 bits give `u` uniform in `[-1, 1)`, its low 7 bits the layer `i`. Inside the
/// layer's rectangle (`|u| < x_{i+1} / x_i`, about 99% of draws) the result is `u x_i`; in a
/// wedge one more `u64` decides acceptance against `exp(-x^2 / 2)`; from the base layer the tail
/// beyond `R = 3.4426` is drawn by Marsaglia's method (two `u64` per try, `ln` of
/// [`open01_f64`]). Only correctly rounded IEEE operations (`+ - * /`, `sqrt`) and the pure-Rust
/// `libm::exp` / `libm::log` are involved (tables included), so unlike samplers built on the
/// platform's `exp` / `ln` (such as `rand_distr::StandardNormal`) the numbers cannot drift
/// between machines. Stateless: each call consumes whole attempts, nothing is carried over.
#[derive(Debug, Clone, Copy)]
pub struct PortableNormal {
    tables: &'static ZigguratTables,
}

#[derive(Debug)]
struct ZigguratTables {
    /// Layer edges: `x[0] = V / f(R)` (the base layer's equivalent width), `x[1] = R`, ...,
    /// `x[128] = 0`.
    x: [f64; ZIG_LAYERS + 1],
    /// `f(x[i]) = exp(-x[i]^2 / 2)`.
    f: [f64; ZIG_LAYERS + 1],
    /// `x[i + 1] / x[i]`: the part of layer `i` inside the density.
    ratio: [f64; ZIG_LAYERS],
}

const ZIG_LAYERS: usize = 128;
/// Start of the tail (Doornik, 2005, 128 layers).
const ZIG_R: f64 = 3.442_619_855_899;
/// The area of each layer.
const ZIG_V: f64 = 9.912_563_035_262_17e-3;

static ZIGGURAT: std::sync::OnceLock<ZigguratTables> = std::sync::OnceLock::new();

fn ziggurat_tables() -> ZigguratTables {
    let mut x = [0.0; ZIG_LAYERS + 1];
    let mut f = [0.0; ZIG_LAYERS + 1];
    let density = |t: f64| libm::exp(-0.5 * t * t);
    let mut fi = density(ZIG_R);
    x[0] = ZIG_V / fi;
    x[1] = ZIG_R;
    for i in 2..ZIG_LAYERS {
        x[i] = (-2.0 * libm::log(ZIG_V / x[i - 1] + fi)).sqrt();
        fi = density(x[i]);
    }
    x[ZIG_LAYERS] = 0.0;
    for i in 0..=ZIG_LAYERS {
        f[i] = density(x[i]);
    }
    let mut ratio = [0.0; ZIG_LAYERS];
    for i in 0..ZIG_LAYERS {
        ratio[i] = x[i + 1] / x[i];
    }
    ZigguratTables { x, f, ratio }
}

impl Default for PortableNormal {
    fn default() -> Self {
        Self::new()
    }
}

impl PortableNormal {
    /// The sampler (its tables are computed once per process).
    pub fn new() -> Self {
        PortableNormal {
            tables: ZIGGURAT.get_or_init(ziggurat_tables),
        }
    }

    /// The next standard normal draw.
    #[inline]
    pub fn sample<R: rand::RngCore + ?Sized>(&self, rng: &mut R) -> f64 {
        let t = self.tables;
        loop {
            let bits = rng.next_u64();
            let i = (bits & (ZIG_LAYERS as u64 - 1)) as usize;
            let u = 2.0 * ((bits >> 11) as f64 * (1.0 / (1u64 << 53) as f64)) - 1.0;
            if u.abs() < t.ratio[i] {
                return u * t.x[i];
            }
            if i == 0 {
                // the tail beyond R (Marsaglia, 1964)
                loop {
                    let a = -libm::log(open01_f64(rng)) / ZIG_R;
                    let b = -libm::log(open01_f64(rng));
                    if 2.0 * b > a * a {
                        return if u < 0.0 { -(ZIG_R + a) } else { ZIG_R + a };
                    }
                }
            }
            let x = u * t.x[i];
            let y = t.f[i] + unit_f64(rng) * (t.f[i + 1] - t.f[i]);
            if y < libm::exp(-0.5 * x * x) {
                return x;
            }
        }
    }
}

/// One standard normal draw from `rng` ([`PortableNormal`]).
pub fn standard_normal<R: rand::RngCore + ?Sized>(rng: &mut R) -> f64 {
    PortableNormal::new().sample(rng)
}

fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::abs_diff_eq;
    use rand::RngCore;

    const FIRST_OF_SEED_0: u64 = 13_080_132_717_333_068_652;

    #[test]
    fn streams_are_pure_and_distinct() {
        assert_eq!(stream(7, &[1, 2]).next_u64(), stream(7, &[1, 2]).next_u64());
        assert_ne!(stream(7, &[1, 2]).next_u64(), stream(7, &[2, 1]).next_u64());
        assert_ne!(stream(7, &[1]).next_u64(), stream(8, &[1]).next_u64());
        assert_ne!(stream(7, &[]).next_u64(), stream(7, &[0]).next_u64());
    }

    #[test]
    fn chacha_is_the_portable_reference() {
        // ChaCha8 with the all-zero key: a fixed value on every platform.
        // ChaCha8 keyed by rand's seed_from_u64(0) expansion; fixed by the algorithm, so a
        // change here means results stop reproducing across versions.
        let mut a = seeded(0);
        let first = a.next_u64();
        assert_eq!(first, seeded(0).next_u64());
        assert_eq!(first, FIRST_OF_SEED_0);
    }

    #[test]
    fn ziggurat_tables_are_a_proper_ziggurat() {
        let t = ziggurat_tables();
        // edges decrease from R to 0; every layer has area V: x_i (f(x_{i+1}) - f(x_i)) = V
        for i in 1..ZIG_LAYERS {
            assert!(t.x[i] > t.x[i + 1], "layer {i}");
        }
        for i in 1..ZIG_LAYERS - 1 {
            let area = t.x[i] * (t.f[i + 1] - t.f[i]);
            assert!(
                abs_diff_eq!(area, ZIG_V, epsilon = 1e-12),
                "layer {i}: area {area}"
            );
        }
        // the top layer closes at the mode: f(x_127) + V / x_127 ~ 1
        let top = t.f[ZIG_LAYERS - 1] + ZIG_V / t.x[ZIG_LAYERS - 1];
        assert!(abs_diff_eq!(top, 1.0, epsilon = 1e-9), "{top}");
    }

    #[test]
    fn portable_normal_follows_the_normal_law() {
        let mut rng = seeded(11);
        let n = PortableNormal::new();
        let k = 200_000;
        let mut xs: Vec<f64> = (0..k).map(|_| n.sample(&mut rng)).collect();
        let m = xs.iter().sum::<f64>() / k as f64;
        let var = xs.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / k as f64;
        // standard errors: mean 1/sqrt(k) ~ 0.0022, variance sqrt(2/k) ~ 0.0032
        assert!(abs_diff_eq!(m, 0.0, epsilon = 0.011), "mean {m}");
        assert!(abs_diff_eq!(var, 1.0, epsilon = 0.016), "variance {var}");
        // tails: P(|Z| > 2) = 0.0455 (sd 4.7e-4), P(|Z| > R = 3.4426) = 5.76e-4 (sd 5.4e-5)
        let beyond = |c: f64| xs.iter().filter(|x| x.abs() > c).count() as f64 / k as f64;
        assert!(
            abs_diff_eq!(beyond(2.0), 0.045_500, epsilon = 0.0025),
            "{}",
            beyond(2.0)
        );
        assert!(
            abs_diff_eq!(beyond(ZIG_R), 5.76e-4, epsilon = 2.7e-4),
            "{}",
            beyond(ZIG_R)
        );
        // Kolmogorov-Smirnov against Phi(x) = (1 + erf(x / sqrt 2)) / 2: D < 1.63 / sqrt(k)
        // at the 1% level (0.0036 here)
        xs.sort_unstable_by(f64::total_cmp);
        let d = xs
            .iter()
            .enumerate()
            .map(|(i, &x)| {
                let cdf = 0.5 * (1.0 + libm::erf(x / std::f64::consts::SQRT_2));
                (cdf - i as f64 / k as f64)
                    .abs()
                    .max((cdf - (i + 1) as f64 / k as f64).abs())
            })
            .fold(0.0, f64::max);
        assert!(d < 1.63 / (k as f64).sqrt(), "KS distance {d}");
        // a pure function of the stream
        let mut rng2 = seeded(11);
        let first = n.sample(&mut rng2);
        let mut rng3 = seeded(11);
        assert_eq!(standard_normal(&mut rng3), first);
    }
}
