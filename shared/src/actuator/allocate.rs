//! Thrust allocation: from a commanded wrench `tau` to eight thrusts `f` with `B f = tau`
//! and `lo_i <= f_i <= hi_i` per thruster (`lo_i < 0 < hi_i`; asymmetric for the T200).
//!
//! # The rule
//!
//! The attainable set is `W = { B f : lo <= f <= hi }`, a convex polytope around 0.
//!
//! 1. `tau` in `W` (attainable): `f` is the thrust vector of least Euclidean norm among all
//!    `f` with `B f = tau` and `lo <= f <= hi` (unique: a strictly convex QP).
//!    `saturated = false`, `scale = 1`, `B f = tau`.
//! 2. `tau` not in `W`: the direction is kept and the length cut: `lambda` is the largest
//!    number in `[0, 1)` with `lambda tau` in `W`, and `f` is the thrust vector of rule 1 for
//!    `lambda tau` (at least one thruster is then at a limit). `saturated = true`,
//!    `scale = lambda`, `B f = lambda tau`. Equivalently `1 / lambda` is the least, over all
//!    `f` with `B f = tau`, of the largest ratio of a thrust to its own limit (`f_i / hi_i`
//!    or `f_i / lo_i`, whichever is not negative).
//! 3. `tau` with a NaN or infinite component: no thrust, `f = 0`, `B f = 0`,
//!    `saturated = true`, `scale = 0`. A finite but huge `tau` (1e300) follows rule 2 with
//!    a tiny `scale`: `f` is always finite.
//!
//! Tolerances: a `tau` outside `W` by no more than a relative 1e-12 counts as attainable
//! (its `B f` then differs from it by that much); the thrusts are those of the exact rule to
//! about 1e-12 of the largest limit (the polygon below is widened by that much against
//! rounding), and always within their limits exactly (clamped).
//!
//! # How
//!
//! Write `f = f0 + N z` with `f0 = B^+ tau` (the pseudo-inverse, orthogonal to the null
//! space) and `N` an orthonormal basis of the null space of `B` (8x2): then
//! `|f|^2 = |f0|^2 + |z|^2`, and rule 1 is the point nearest the origin of the convex
//! polygon `{ z : lo <= f0 + N z <= hi }` (16 half-planes) in the plane.
//!
//! - Common case: `f0` within the limits. `z = 0`, `f = f0` (two 6x8 products).
//! - Otherwise, `lambda*`. `W` is a zonotope (the image of a box), and its facets are known
//!   once `B` is: each facet is parallel to five linearly independent columns of `B`, so its
//!   normal `y` is orthogonal to them, and `W = { tau : +-y.tau <= h(+-y) }` over these
//!   normals, with the support `h(y) = sum_i max(hi_i y.b_i, lo_i y.b_i)`.
//!   `Allocator::new` computes the (at most C(8, 5) = 56) normals and stores `+-y / h(+-y)`;
//!   then `lambda* = 1 / max(+-y.tau / h(+-y))` is exact, with no iteration or tolerance
//!   (`tau` is attainable when `lambda* >= 1`).
//! - Then the polygon of `lambda tau` (`lambda` = 1 or `lambda*`), by clipping a box that
//!   holds it with the 16 half-planes (Sutherland-Hodgman on a fixed array), each widened by
//!   1e-12 of the largest limit so that a polygon that is one point (the usual case on the
//!   boundary of `W`) does not vanish in rounding. The origin is outside it (`f0` violates a
//!   limit), so the nearest point is the nearest point of its edges.
//! - Should the polygon still come out empty (it has not in any test), `lambda` is cut by
//!   1e-9 and tried again, and last the pseudo-inverse is scaled down uniformly (always
//!   within limits): never a panic, never a non-finite thrust.
//!
//! Cost (this machine, `allocate::tests::timing`, while other builds ran): the common case
//! about 0.02 us, otherwise about 0.5 us (the slowest command 0.6 us); bounded (fixed loop
//! counts: 112 facets, 16 clips of at most 32 vertices) and allocation-free (fixed-size
//! types).

use super::{Matrix6x8, Matrix8x6, Vector8, N_THRUSTERS};
use crate::types::{Matrix6, Vector6};
use nalgebra::SMatrix;

/// Number of five-column subsets of eight columns: the most facet normals of `W`.
const N_NORMALS: usize = 56;

/// Each normal and its negative.
const N_FACETS: usize = 2 * N_NORMALS;

/// Most vertices a clipped polygon may hold: a box (4) plus one per half-plane (16), with
/// room to spare for near-duplicate vertices made by rounding (extra ones are dropped).
const MAX_VERTICES: usize = 32;

/// Vertices of a polygon in the plane of `z`.
type Polygon = [[f64; 2]; MAX_VERTICES];

/// The half-planes are widened by this much of the largest limit.
const SLACK_REL: f64 = 1e-12;

/// `tau` outside `W` by no more than this (relative) counts as attainable.
const ATTAINABLE_REL: f64 = 1e-12;

/// A five-column subset whose volume is below this (relative to the product of the column
/// norms) is taken as linearly dependent (it spans no facet).
const RANK_REL: f64 = 1e-10;

/// The allocation of one command.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Allocation {
    /// The thrusts (N).
    pub f: Vector8,
    /// `B f`, the wrench they make.
    pub tau: Vector6,
    /// The command was not attainable and was scaled down.
    pub saturated: bool,
    /// `B f = scale * tau_cmd`; 1 when attainable.
    pub scale: f64,
}

/// `B` cannot make every wrench (its rank is below 6), or a limit is not `lo < 0 < hi`.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum AllocatorError {
    #[error("the configuration matrix B does not span all six axes (B B^T is singular)")]
    RankDeficient,
    #[error("thruster {0}: the limits must be lo < 0 < hi and finite")]
    Limits(usize),
}

/// Which branch of the rule produced an allocation (for the tests).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Path {
    /// `f0` within limits.
    PseudoInverse,
    /// Attainable, `f0` outside the limits: the nearest point of the polygon.
    MinNorm,
    /// Not attainable: `lambda*`, then the nearest point.
    Scaled,
    /// A NaN or infinite component.
    NonFinite,
    /// The polygon came out empty: `lambda` cut by 1e-9.
    Shrunk,
    /// Last resort: the pseudo-inverse scaled down uniformly.
    Uniform,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Allocator {
    b: Matrix6x8,
    b_pinv: Matrix8x6,
    lo: Vector8,
    hi: Vector8,
    /// Row i: thruster i's row of the null-space basis `N`.
    null: [[f64; 2]; N_THRUSTERS],
    /// Row k: a facet normal of `W` over its support, `y / h(y)`, so that
    /// `W = { tau : facets tau <= 1 }` (unused rows are zero).
    facets: [[f64; 6]; N_FACETS],
    /// `|z_j| <= z_box[j]` holds every point of every polygon.
    z_box: [f64; 2],
    /// How far each half-plane is widened (N).
    slack: f64,
}

impl Allocator {
    pub fn new(b: Matrix6x8, lo: Vector8, hi: Vector8) -> Result<Self, AllocatorError> {
        for i in 0..lo.len() {
            if !(lo[i].is_finite() && hi[i].is_finite() && lo[i] < 0.0 && 0.0 < hi[i]) {
                return Err(AllocatorError::Limits(i));
            }
        }
        if !b.iter().all(|v| v.is_finite()) {
            return Err(AllocatorError::RankDeficient);
        }
        let bbt: Matrix6 = b * b.transpose();
        let inv = bbt.try_inverse().ok_or(AllocatorError::RankDeficient)?;
        let b_pinv = b.transpose() * inv;
        let null_basis = null_space(&b, &b_pinv).ok_or(AllocatorError::RankDeficient)?;
        let null = std::array::from_fn(|i| [null_basis[0][i], null_basis[1][i]]);

        let facets = facets(&b, &lo, &hi);
        if facets.iter().flatten().all(|v| *v == 0.0) {
            return Err(AllocatorError::RankDeficient);
        }

        let reach = lo.abs().sup(&hi);
        let slack = SLACK_REL * reach.max();
        // z = N^T f with f in the widened box (f0 is orthogonal to N): a bound, with margin.
        let z_box = std::array::from_fn(|j| {
            let s: f64 = (0..N_THRUSTERS)
                .map(|i| null_basis[j][i].abs() * (reach[i] + slack))
                .sum();
            2.0 * s + 1.0
        });
        Ok(Self {
            b,
            b_pinv,
            lo,
            hi,
            null,
            facets,
            z_box,
            slack,
        })
    }

    pub fn b(&self) -> &Matrix6x8 {
        &self.b
    }

    /// The thrusts of least norm that make `tau`, whatever the limits: `B^+ tau`.
    pub fn least_norm(&self, tau: &Vector6) -> Vector8 {
        self.b_pinv * tau
    }

    pub fn lower(&self) -> &Vector8 {
        &self.lo
    }

    pub fn upper(&self) -> &Vector8 {
        &self.hi
    }

    /// A box that holds every attainable wrench: `|tau_j| <= sum_i |B_ji| max(hi_i, -lo_i)`.
    pub fn bound(&self) -> [f64; 6] {
        std::array::from_fn(|j| {
            (0..self.lo.len())
                .map(|i| self.b[(j, i)].abs() * self.hi[i].max(-self.lo[i]))
                .sum()
        })
    }

    /// The thrusts for `tau`, by the rule of the module.
    pub fn allocate(&self, tau: &Vector6) -> Allocation {
        self.allocate_path(tau).0
    }

    pub(crate) fn allocate_path(&self, tau: &Vector6) -> (Allocation, Path) {
        let f0 = self.b_pinv * tau;
        if self.within(&f0, 0.0) {
            return (self.done(f0, false, 1.0), Path::PseudoInverse);
        }
        self.slow(tau, f0)
    }

    /// `f0` violates a limit (or is not finite).
    #[cold]
    fn slow(&self, tau: &Vector6, f0: Vector8) -> (Allocation, Path) {
        if !tau.iter().all(|v| v.is_finite()) {
            let zero = Allocation {
                f: Vector8::zeros(),
                tau: Vector6::zeros(),
                saturated: true,
                scale: 0.0,
            };
            return (zero, Path::NonFinite);
        }
        // Work with the direction u (largest component 1): no overflow for huge tau.
        let m = tau.amax();
        let u = tau / m;
        let lam_u = self.gauge(&u);
        if !(lam_u.is_finite() && lam_u > 0.0) {
            return (self.uniform(&(self.b_pinv * u), m), Path::Uniform);
        }
        if lam_u >= m * (1.0 - ATTAINABLE_REL) {
            // Attainable: rule 1 for tau (or for the point of W a rounding away).
            let (f0, lam) = if lam_u >= m {
                (f0, m)
            } else {
                (self.b_pinv * (u * lam_u), lam_u)
            };
            if let Some(f) = self.nearest(&f0) {
                return (self.done(f, false, 1.0), Path::MinNorm);
            }
            return self.shrunk(&u, lam, m);
        }
        let f0 = self.b_pinv * (u * lam_u);
        if let Some(f) = self.nearest(&f0) {
            return (self.done(f, true, lam_u / m), Path::Scaled);
        }
        self.shrunk(&u, lam_u, m)
    }

    /// The polygon of `lam u` came out empty: try a little less, then uniform scaling.
    #[cold]
    fn shrunk(&self, u: &Vector6, lam: f64, m: f64) -> (Allocation, Path) {
        let lam = lam * (1.0 - 1e-9);
        let f0 = self.b_pinv * (u * lam);
        if let Some(f) = self.nearest(&f0) {
            return (self.done(f, true, lam / m), Path::Shrunk);
        }
        (self.uniform(&(self.b_pinv * u), m), Path::Uniform)
    }

    /// The pseudo-inverse of `u` (tau = m u) scaled down uniformly to the limits.
    fn uniform(&self, fu: &Vector8, m: f64) -> Allocation {
        let mut rho: f64 = 0.0;
        for i in 0..N_THRUSTERS {
            rho = rho.max((fu[i] / self.hi[i]).max(fu[i] / self.lo[i]));
        }
        if !(rho.is_finite() && rho > 0.0) {
            return self.done(Vector8::zeros(), true, 0.0);
        }
        let lam = (1.0 / rho).min(m);
        self.done(fu * lam, lam < m, lam / m)
    }

    fn done(&self, f: Vector8, saturated: bool, scale: f64) -> Allocation {
        let f = f.sup(&self.lo).inf(&self.hi);
        Allocation {
            f,
            tau: self.b * f,
            saturated,
            scale,
        }
    }

    /// Every thrust within its limits widened by `slack` (false for a NaN).
    fn within(&self, f: &Vector8, slack: f64) -> bool {
        let mut ok = true;
        for i in 0..N_THRUSTERS {
            ok &= f[i] >= self.lo[i] - slack && f[i] <= self.hi[i] + slack;
        }
        ok
    }

    /// The largest `lambda` with `lambda u` in `W` (exact: the facets of the zonotope):
    /// `1 / max_k (y_k . u) / h(y_k)`; infinite if `u` is 0 or NaN.
    fn gauge(&self, u: &Vector6) -> f64 {
        // Four running maxima over the rows, so that the loop vectorises.
        let mut m = [0.0f64; 4];
        for rows in self.facets.chunks_exact(4) {
            for (mk, row) in m.iter_mut().zip(rows) {
                let v = row[0] * u[0]
                    + row[1] * u[1]
                    + row[2] * u[2]
                    + row[3] * u[3]
                    + row[4] * u[4]
                    + row[5] * u[5];
                if v > *mk {
                    *mk = v;
                }
            }
        }
        1.0 / m[0].max(m[1]).max(m[2].max(m[3]))
    }

    /// The thrusts of least norm `f = f0 + N z` within the limits, `None` if there are none.
    fn nearest(&self, f0: &Vector8) -> Option<Vector8> {
        let s = self.slack;
        if self.within(f0, s) {
            return Some(*f0);
        }
        let [bx, by] = self.z_box;
        let mut a: Polygon = [[0.0; 2]; MAX_VERTICES];
        let mut scratch: Polygon = [[0.0; 2]; MAX_VERTICES];
        a[..4].copy_from_slice(&[[-bx, -by], [bx, -by], [bx, by], [-bx, by]]);
        let mut n = 4;
        for i in 0..N_THRUSTERS {
            let [nx, ny] = self.null[i];
            let up = self.hi[i] + s - f0[i];
            let down = f0[i] - self.lo[i] + s;
            if nx * nx + ny * ny < 1e-24 {
                // This thruster is not in the null space: f_i = f0_i whatever z.
                if up < 0.0 || down < 0.0 {
                    return None;
                }
                continue;
            }
            n = clip(&mut a, n, [nx, ny], up, &mut scratch);
            n = clip(&mut a, n, [-nx, -ny], down, &mut scratch);
            if n == 0 {
                return None;
            }
        }
        // The origin is outside (f0 violates a limit): the nearest point is on an edge.
        let mut best = [0.0; 2];
        let mut best_d = f64::INFINITY;
        let mut prev = n - 1;
        for k in 0..n {
            let (p, q) = (a[prev], a[k]);
            prev = k;
            let d = [q[0] - p[0], q[1] - p[1]];
            let dd = d[0] * d[0] + d[1] * d[1];
            let t = if dd > 0.0 {
                (-(p[0] * d[0] + p[1] * d[1]) / dd).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let c = [p[0] + t * d[0], p[1] + t * d[1]];
            let cd = c[0] * c[0] + c[1] * c[1];
            if cd < best_d {
                best_d = cd;
                best = c;
            }
        }
        let mut f = *f0;
        for i in 0..N_THRUSTERS {
            f[i] += self.null[i][0] * best[0] + self.null[i][1] * best[1];
        }
        f.iter().all(|v| v.is_finite()).then_some(f)
    }
}

/// Clip the convex polygon `poly[..n]` with `a . z <= c`, in place (through `out`); its
/// new vertex count.
fn clip(poly: &mut Polygon, n: usize, a: [f64; 2], c: f64, out: &mut Polygon) -> usize {
    let dist = |v: [f64; 2]| a[0] * v[0] + a[1] * v[1] - c;
    if poly[..n].iter().all(|&v| dist(v) <= 0.0) {
        return n; // nothing is cut (the common case)
    }
    let mut m = 0;
    let mut push = |v: [f64; 2]| {
        if m < MAX_VERTICES {
            out[m] = v;
            m += 1;
        }
    };
    let mut p = poly[n - 1];
    let mut dp = dist(p);
    for &q in &poly[..n] {
        // The edge from p to q.
        let dq = dist(q);
        if (dp < 0.0 && dq > 0.0) || (dp > 0.0 && dq < 0.0) {
            let t = dp / (dp - dq);
            push([p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])]);
        }
        if dq <= 0.0 {
            push(q);
        }
        (p, dp) = (q, dq);
    }
    poly[..m].copy_from_slice(&out[..m]);
    m
}

/// An orthonormal basis of the null space of `B` (rank 6: two vectors), by Gram-Schmidt
/// on the columns of the projector `I - B^+ B`.
fn null_space(b: &Matrix6x8, b_pinv: &Matrix8x6) -> Option<[Vector8; 2]> {
    let proj = SMatrix::<f64, N_THRUSTERS, N_THRUSTERS>::identity() - b_pinv * b;
    let mut cols: [Vector8; N_THRUSTERS] = std::array::from_fn(|j| proj.column(j).into_owned());
    let mut basis = [Vector8::zeros(); 2];
    for k in 0..2 {
        let (j, norm) =
            cols.iter()
                .map(|c| c.norm())
                .enumerate()
                .fold(
                    (0, 0.0),
                    |best, (j, nrm)| if nrm > best.1 { (j, nrm) } else { best },
                );
        if norm <= 1e-6 {
            return None;
        }
        let mut v = cols[j] / norm;
        // Once more into the null space and against the first vector, for accuracy.
        v -= b_pinv * (b * v);
        if k == 1 {
            v -= basis[0] * basis[0].dot(&v);
        }
        v /= v.norm();
        basis[k] = v;
        for c in cols.iter_mut() {
            *c -= v * v.dot(c);
        }
    }
    Some(basis)
}

/// The facet normals of `W` (from every linearly independent five-column subset of `B`),
/// each over its support: rows `y / h(y)` and `-y / h(-y)`.
fn facets(b: &Matrix6x8, lo: &Vector8, hi: &Vector8) -> [[f64; 6]; N_FACETS] {
    let mut facets = [[0.0; 6]; N_FACETS];
    let mut k = 0;
    // The subset is every column but the three a < b < c.
    for xa in 0..N_THRUSTERS {
        for xb in xa + 1..N_THRUSTERS {
            for xc in xb + 1..N_THRUSTERS {
                let cols: [usize; 5] = {
                    let mut s = [0; 5];
                    let mut n = 0;
                    for i in 0..N_THRUSTERS {
                        if i != xa && i != xb && i != xc {
                            s[n] = i;
                            n += 1;
                        }
                    }
                    s
                };
                // y_j = (-1)^j det(B_S without row j): orthogonal to every column of B_S.
                let mut y = Vector6::zeros();
                for j in 0..6 {
                    let minor = SMatrix::<f64, 5, 5>::from_fn(|r, c| {
                        let row = if r < j { r } else { r + 1 };
                        b[(row, cols[c])]
                    });
                    let sign = if j % 2 == 0 { 1.0 } else { -1.0 };
                    y[j] = sign * minor.determinant();
                }
                let volume: f64 = cols.iter().map(|&c| b.column(c).norm()).product();
                let ny = y.norm();
                if ny > RANK_REL * volume && ny.is_finite() {
                    y /= ny;
                    // h(y) = sum_i max(hi_i y.b_i, lo_i y.b_i): y.b_i = 0 for i in S.
                    let (mut hp, mut hn) = (0.0, 0.0);
                    for i in [xa, xb, xc] {
                        let d = y.dot(&b.column(i));
                        hp += (hi[i] * d).max(lo[i] * d);
                        hn += (-hi[i] * d).max(-lo[i] * d);
                    }
                    if hp > 0.0 && hn > 0.0 {
                        facets[2 * k] = (y / hp).into();
                        facets[2 * k + 1] = (-y / hn).into();
                    }
                }
                k += 1;
            }
        }
    }
    facets
}

#[cfg(test)]
#[path = "allocate_tests.rs"]
mod tests;
