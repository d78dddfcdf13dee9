//! Restarted GMRES for the policy-evaluation systems `(I - gamma P_pi) v = r_pi`.
//!
//! Hand-written because the system is only ever touched through a sparse matrix-vector product
//! and no maintained Rust crate offers a matrix-free Krylov solver. Modified Gram-Schmidt Arnoldi
//! with Givens rotations (Saad and Schultz, 1986).
//!
//! ## References
//! - Y. Saad, M. H. Schultz. GMRES: A generalized minimal residual algorithm for solving
//!   nonsymmetric linear systems. *SIAM J. Sci. Stat. Comput.* 7(3), 1986.

/// Outcome of a GMRES solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct GmresReport {
    /// Matrix-vector products used inside Arnoldi cycles (the residual checks between cycles
    /// are not counted).
    pub iterations: usize,
    /// The final residual, max norm, recomputed from scratch.
    pub residual: f64,
    /// Whether `residual <= tol`.
    pub converged: bool,
}

/// The large buffers of [`gmres`] (the Krylov basis and a work vector), kept between solves so
/// that repeated solves (policy iteration) do not allocate and fault in fresh memory each time.
#[derive(Debug, Default)]
pub(crate) struct Workspace {
    basis: Vec<Vec<f64>>,
    w: Vec<f64>,
}

/// Solve `A x = b` from the initial guess in `x`, until `||b - A x||_inf <= tol`.
///
/// `apply(v, out)` writes `A v` into `out`. Convergence is always decided on the true residual,
/// recomputed at the end of each cycle. Inside a cycle, GMRES only knows the 2-norm of its
/// residual; a cycle ends when that estimate, divided by the ratio `||r||_2 / ||r||_inf` of the
/// cycle's starting residual, falls below `tol / 2` (an estimate of the max norm; if it was
/// optimistic, the next cycle continues from there).
///
/// Deterministic: the reductions (dot products, norms) run in a fixed order, so the result does
/// not depend on the machine's thread count even when `apply` is parallel.
pub(crate) fn gmres<F>(
    apply: F,
    b: &[f64],
    x: &mut [f64],
    tol: f64,
    restart: usize,
    max_iterations: usize,
    workspace: &mut Workspace,
) -> GmresReport
where
    F: Fn(&[f64], &mut [f64]),
{
    let n = b.len();
    let m = restart.max(1).min(n.max(1)).min(max_iterations.max(1));
    // basis[i]: the Arnoldi vectors of the current cycle, reused across cycles and solves.
    let Workspace { basis, w } = workspace;
    if basis.first().is_some_and(|v| v.len() != n) {
        basis.clear();
    }
    if basis.is_empty() {
        basis.push(vec![0.0; n]);
    }
    w.resize(n, 0.0);
    // h[k * (m + 1) + i]: entry (i, k) of the Hessenberg matrix, column-major.
    let mut h = vec![0.0; (m + 1) * m];
    let (mut cs, mut sn, mut g) = (vec![0.0; m], vec![0.0; m], vec![0.0; m + 1]);
    let mut y = vec![0.0; m];
    let mut iterations = 0;
    loop {
        // True residual r = b - A x.
        apply(x, w);
        let r = &mut basis[0];
        for ((ri, bi), wi) in r.iter_mut().zip(b).zip(w.iter()) {
            *ri = bi - wi;
        }
        let residual = max_abs(r);
        if residual <= tol || residual.is_nan() || iterations >= max_iterations {
            return GmresReport {
                iterations,
                residual,
                converged: residual <= tol,
            };
        }
        // The 2-norm of r, scaled by its max norm first so that it cannot overflow.
        r.iter_mut().for_each(|v| *v /= residual);
        let unit = norm2(r);
        scale(r, 1.0 / unit);
        let beta = residual * unit;
        let inner_tol = 0.5 * tol * (beta / residual);
        g.iter_mut().for_each(|v| *v = 0.0);
        g[0] = beta;
        let mut k = 0; // columns built in this cycle
        while k < m && iterations < max_iterations {
            apply(&basis[k], w);
            iterations += 1;
            let col = &mut h[k * (m + 1)..(k + 1) * (m + 1)];
            // Modified Gram-Schmidt, each subtraction fused with the next product (one pass
            // over `w` per basis vector; the same operations in the same order as a `dot`
            // after each `axpy`).
            let mut hik = dot(w, &basis[0]);
            for i in 0..k {
                col[i] = hik;
                hik = axpy_dot(-hik, &basis[i], w, Some(&basis[i + 1]));
            }
            col[k] = hik;
            let hnext = axpy_dot(-hik, &basis[k], w, None).sqrt();
            col[k + 1] = hnext;
            for i in 0..k {
                let (a, c) = (col[i], col[i + 1]);
                col[i] = cs[i] * a + sn[i] * c;
                col[i + 1] = -sn[i] * a + cs[i] * c;
            }
            let (a, c) = (col[k], col[k + 1]);
            let rho = a.hypot(c);
            let (ck, sk) = if rho == 0.0 {
                (1.0, 0.0)
            } else {
                (a / rho, c / rho)
            };
            cs[k] = ck;
            sn[k] = sk;
            col[k] = rho;
            col[k + 1] = 0.0;
            g[k + 1] = -sk * g[k];
            g[k] *= ck;
            k += 1;
            if g[k].abs() <= inner_tol || hnext <= f64::EPSILON * beta || k == m {
                break;
            }
            if basis.len() <= k {
                basis.push(vec![0.0; n]);
            }
            let inv = 1.0 / hnext;
            for (v, x) in basis[k].iter_mut().zip(w.iter()) {
                *v = x * inv;
            }
        }
        // Back-substitution for y, then x += V y.
        for i in (0..k).rev() {
            let s: f64 = (i + 1..k).map(|j| h[j * (m + 1) + i] * y[j]).sum();
            let hii = h[i * (m + 1) + i];
            y[i] = if hii == 0.0 { 0.0 } else { (g[i] - s) / hii };
        }
        for (yi, vi) in y.iter().zip(basis.iter()).take(k) {
            axpy(*yi, vi, x);
        }
    }
}

/// Lanes of the fixed-order reductions: wide enough to vectorise, fixed so results never depend
/// on the hardware or the thread count.
const LANES: usize = 8;

/// `sum_i a_i b_i`, accumulated in [`LANES`] interleaved partial sums combined in a fixed order.
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    debug_assert_eq!(a.len(), b.len());
    let mut acc = [0.0; LANES];
    let (ca, cb) = (a.chunks_exact(LANES), b.chunks_exact(LANES));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for l in 0..LANES {
            acc[l] += x[l] * y[l];
        }
    }
    for (l, (x, y)) in ra.iter().zip(rb).enumerate() {
        acc[l] += x * y;
    }
    combine(acc)
}

/// `y += alpha x`, then `dot(y, z)` (`dot(y, y)` when `z` is `None`) in one pass: bit for bit
/// [`axpy`] followed by [`dot`], each entry of `y` updated before it enters its lane's sum.
fn axpy_dot(alpha: f64, x: &[f64], y: &mut [f64], z: Option<&[f64]>) -> f64 {
    match z {
        Some(z) => axpy_dot_lanes::<false>(alpha, x, y, z),
        // `z` is not read when `SELF`: `x` stands in for it, with the right length
        None => axpy_dot_lanes::<true>(alpha, x, y, x),
    }
}

/// The loop of [`axpy_dot`]: the second factor of each product is the updated `y` itself when
/// `SELF`, else `z` (one loop for both, the choice folded at compile time).
#[inline(always)]
fn axpy_dot_lanes<const SELF: bool>(alpha: f64, x: &[f64], y: &mut [f64], z: &[f64]) -> f64 {
    debug_assert_eq!(x.len(), y.len());
    debug_assert_eq!(z.len(), y.len());
    let mut acc = [0.0; LANES];
    let n = y.len();
    let whole = n - n % LANES;
    for ((xc, yc), zc) in x[..whole]
        .chunks_exact(LANES)
        .zip(y[..whole].chunks_exact_mut(LANES))
        .zip(z[..whole].chunks_exact(LANES))
    {
        for l in 0..LANES {
            yc[l] += alpha * xc[l];
            acc[l] += yc[l] * if SELF { yc[l] } else { zc[l] };
        }
    }
    for (l, i) in (whole..n).enumerate() {
        y[i] += alpha * x[i];
        acc[l] += y[i] * if SELF { y[i] } else { z[i] };
    }
    combine(acc)
}

/// `sum_i a_i`, in the same fixed order as [`dot`].
pub(crate) fn sum(a: &[f64]) -> f64 {
    let mut acc = [0.0; LANES];
    let chunks = a.chunks_exact(LANES);
    let rest = chunks.remainder();
    for x in chunks {
        for l in 0..LANES {
            acc[l] += x[l];
        }
    }
    for (l, x) in rest.iter().enumerate() {
        acc[l] += x;
    }
    combine(acc)
}

fn combine(acc: [f64; LANES]) -> f64 {
    ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]))
}

fn norm2(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

fn max_abs(a: &[f64]) -> f64 {
    // NaN propagates: a NaN residual must never pass for convergence.
    a.iter().fold(0.0f64, |m, &v| {
        if v.is_nan() || m.is_nan() {
            f64::NAN
        } else {
            m.max(v.abs())
        }
    })
}

/// `y += alpha x`.
fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += alpha * xi;
    }
}

fn scale(x: &mut [f64], alpha: f64) {
    x.iter_mut().for_each(|v| *v *= alpha);
}

#[cfg(test)]
mod tests {
    use approx::assert_abs_diff_eq;

    use super::*;

    #[test]
    fn fused_axpy_dot_is_axpy_then_dot_bit_for_bit() {
        // lengths around the lane width, values whose products round
        for n in [0usize, 1, 7, 8, 9, 23, 64, 101] {
            let f = |i: usize, k: f64| {
                ((i as f64 + k) * 0.37).sin() * 1e3_f64.powf((i % 5) as f64 - 2.0)
            };
            let x: Vec<f64> = (0..n).map(|i| f(i, 0.1)).collect();
            let y0: Vec<f64> = (0..n).map(|i| f(i, 2.3)).collect();
            let z: Vec<f64> = (0..n).map(|i| f(i, 5.9)).collect();
            let alpha = -0.7431;
            let mut y1 = y0.clone();
            axpy(alpha, &x, &mut y1);
            let (d_z, d_y) = (dot(&y1, &z), dot(&y1, &y1));
            let mut y2 = y0.clone();
            let fused_z = axpy_dot(alpha, &x, &mut y2, Some(&z));
            assert_eq!(y1, y2, "n = {n}");
            let mut y3 = y0.clone();
            let fused_y = axpy_dot(alpha, &x, &mut y3, None);
            assert_eq!(y1, y3, "n = {n}");
            assert_eq!(fused_z.to_bits(), d_z.to_bits(), "n = {n}");
            assert_eq!(fused_y.to_bits(), d_y.to_bits(), "n = {n}");
        }
    }

    #[test]
    fn solves_a_small_nonsymmetric_system() {
        // A = [[2, 1, 0], [0, 3, 1], [1, 0, 4]], x* = [1, -1, 2]  =>  b = [1, -1, 9]
        let a = [[2.0, 1.0, 0.0], [0.0, 3.0, 1.0], [1.0, 0.0, 4.0]];
        let apply = |v: &[f64], out: &mut [f64]| {
            for i in 0..3 {
                out[i] = (0..3).map(|j| a[i][j] * v[j]).sum();
            }
        };
        let mut x = vec![0.0; 3];
        let rep = gmres(
            apply,
            &[1.0, -1.0, 9.0],
            &mut x,
            1e-12,
            2,
            100,
            &mut Workspace::default(),
        );
        assert!(rep.converged, "{rep:?}");
        assert_abs_diff_eq!(x.as_slice(), [1.0, -1.0, 2.0].as_slice(), epsilon = 1e-10);
    }
}
