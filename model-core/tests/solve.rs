//! The closed-form drive solve against the assembled 5×5 system of MODEL.md §5, solved by
//! nalgebra's pivoting LU, at random states and inputs.

use model_core::coefficients::Coefficients;
use model_core::dynamics::{derivative, Row};
use model_core::Params;
use nalgebra::{Matrix5, SVector, Vector5};
use proptest::prelude::*;

fn sg(v: f64) -> f64 {
    (v / 0.005).tanh()
}

/// MODEL.md §5 written out row by row (motor mode for all three).
fn assembled(c: &Coefficients<f64>, s: &[f64; 10], n0: [f64; 3], wind: [f64; 2]) -> Vector5<f64> {
    let [_, xd, _, yd, l, ld, p, pd, t, td] = *s;
    let (sp, cp, st, ct) = (p.sin(), p.cos(), t.sin(), t.cos());
    let (m, g) = (c.m, c.g);
    let vpx = xd + ld * sp + l * cp * pd;
    let vpy = yd + ld * cp * st - l * sp * st * pd + l * cp * ct * td;
    let fx = c.wind_px * (wind[0] - vpx) * (wind[0] - vpx).abs();
    let fy = c.wind_py * (wind[1] - vpy) * (wind[1] - vpy).abs();
    let fwt = c.wind_t * (wind[0] - xd) * (wind[0] - xd).abs();
    let fwg = c.wind_g * (wind[1] - yd) * (wind[1] - yd).abs();
    let t0 = m * (g * cp * ct + l * pd * pd + l * cp * cp * td * td) + fx * sp + fy * cp * st;
    let torque = |i: usize, n: f64| (c.k[i] * (n0[i] - n)).clamp(-c.torque_max[i], c.torque_max[i]);
    let t2 = torque(0, c.kappa[0] * xd);
    let t3 = torque(1, c.kappa[1] * yd);
    let t1 = torque(2, -c.kappa[2] * ld);
    let (ch, ctr, cg) = (c.c[2], c.c[0], c.c[1]);
    let (c2, c3) = (c.c_run[0], c.c_run[1]);
    let s2 = c2 * sg(xd) * cp * ct - sp;
    let s3 = c3 * sg(yd) * cp * ct - cp * st;
    let (i1k1, i2k2, i3k3) =
        (1.0 / c.inv_d[2], 1.0 / c.inv_d[0] - ctr * c.m_t, 1.0 / c.inv_d[1] - cg * c.m_gt);
    #[rustfmt::skip]
    let a = Matrix5::new(
        cp, -sp * st, 0.0, l, 0.0,
        0.0, ct, 0.0, 0.0, l * cp,
        ch * m * sp, ch * m * cp * st, i1k1 + ch * m, 0.0, 0.0,
        i2k2 + ctr * c.m_t - ctr * s2 * m * sp, -ctr * s2 * m * cp * st, -ctr * s2 * m, 0.0, 0.0,
        -cg * s3 * m * sp, i3k3 + cg * c.m_gt - cg * s3 * m * cp * st, -cg * s3 * m, 0.0, 0.0,
    );
    let b = Vector5::new(
        -2.0 * ld * pd - l * sp * cp * td * td - g * sp * ct + (fx * cp - fy * sp * st) / m,
        -2.0 * ld * cp * td + 2.0 * l * sp * pd * td - g * st + fy * ct / m,
        ch * t0 - t1,
        t2 - ctr * (c2 * sg(xd) * c.m_t * g - fwt + s2 * t0),
        t3 - cg * (c3 * sg(yd) * c.m_gt * g - fwg + s3 * t0),
    );
    a.lu().solve(&b).expect("non-singular")
}

proptest! {
    #[test]
    fn closed_form_equals_lu(
        xd in -3.0..3.0f64, yd in -1.0..1.0f64, l in 2.0..50.0f64, ld in -3.0..3.0f64,
        p in -1.0..1.0f64, pd in -0.5..0.5f64, t in -1.0..1.0f64, td in -0.5..0.5f64,
        n0 in proptest::array::uniform3(-1500.0..1500.0f64), wx in -30.0..30.0f64, wy in -30.0..30.0f64,
    ) {
        let c = Coefficients::<f64>::new(&Params::default_crane());
        let s = [0.0, xd, 5.0, yd, l, ld, p, pd, t, td];
        let rows = [Row::Motor { n0: n0[0] }, Row::Motor { n0: n0[1] }, Row::Motor { n0: n0[2] }];
        let e = derivative(&c, &SVector::from(s), &rows, [wx, wy]).unwrap();
        let want = assembled(&c, &s, n0, [wx, wy]);
        let got = [e.ds[1], e.ds[3], e.ds[5], e.ds[7], e.ds[9]];
        for k in 0..5 {
            prop_assert!((got[k] - want[k]).abs() <= 1e-9 * (1.0 + want[k].abs()), "a[{}]: {} vs {}", k, got[k], want[k]);
        }
    }
}
