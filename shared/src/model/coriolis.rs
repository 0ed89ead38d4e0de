//! Coriolis and centripetal matrix `C(nu)` from the mass matrix (Fossen's `m2c`).

use crate::types::{Matrix3, Matrix6, Vector3, Vector6};

/// Cross-product matrix `S(a)`, so that `S(a) b = a x b` (Handbook eq. 2.10).
pub fn skew(a: &Vector3) -> Matrix3 {
    Matrix3::new(0.0, -a[2], a[1], a[2], 0.0, -a[0], -a[1], a[0], 0.0)
}

/// `C(nu) = C_RB(nu) + C_A(nu)` built from `M = M_RB + M_A` (Handbook eq. 3.46 / `m2c`):
/// `C = [[0, -S(M11 nu1 + M12 nu2)], [-S(M11 nu1 + M12 nu2), -S(M21 nu1 + M22 nu2)]]`.
/// Skew-symmetric for any `nu` (the paper's eqs. 10, 11 are not).
pub fn coriolis(m: &Matrix6, nu: &Vector6) -> Matrix6 {
    let sym = (m + m.transpose()) * 0.5;
    let nu1 = nu.fixed_rows::<3>(0);
    let nu2 = nu.fixed_rows::<3>(3);
    let a = sym.fixed_view::<3, 3>(0, 0) * nu1 + sym.fixed_view::<3, 3>(0, 3) * nu2;
    let b = sym.fixed_view::<3, 3>(3, 0) * nu1 + sym.fixed_view::<3, 3>(3, 3) * nu2;
    let sa = -skew(&a);
    let sb = -skew(&b);
    let mut c = Matrix6::zeros();
    c.fixed_view_mut::<3, 3>(0, 3).copy_from(&sa);
    c.fixed_view_mut::<3, 3>(3, 0).copy_from(&sa);
    c.fixed_view_mut::<3, 3>(3, 3).copy_from(&sb);
    c
}
