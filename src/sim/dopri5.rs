//! The Butcher tableau of the Dormand–Prince 5(4) pair with its dense output, which
//! `sim.scheme = "dopri5"` steps with ([`super::adaptive`], SPEC 6.2).

/// The nodes c_i of the Dormand–Prince 5(4) pair (Dormand & Prince 1980).
pub(super) const C: [f64; 7] = [0.0, 0.2, 0.3, 0.8, 8.0 / 9.0, 1.0, 1.0];

/// The coefficients a_ij, row i (stage i + 1), columns j < i. Row 6 is the fifth-order
/// weights b_j, so stage 7 is f at the new point (first same as last).
pub(super) const A: [[f64; 6]; 7] = [
    [0.0; 6],
    [0.2, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
    [
        19372.0 / 6561.0,
        -25360.0 / 2187.0,
        64448.0 / 6561.0,
        -212.0 / 729.0,
        0.0,
        0.0,
    ],
    [
        9017.0 / 3168.0,
        -355.0 / 33.0,
        46732.0 / 5247.0,
        49.0 / 176.0,
        -5103.0 / 18656.0,
        0.0,
    ],
    [
        35.0 / 384.0,
        0.0,
        500.0 / 1113.0,
        125.0 / 192.0,
        -2187.0 / 6784.0,
        11.0 / 84.0,
    ],
];

/// e_j = b_j - b*_j, the fifth-order weights less the embedded fourth-order ones.
pub(super) const E: [f64; 7] = [
    71.0 / 57600.0,
    0.0,
    -71.0 / 16695.0,
    71.0 / 1920.0,
    -17253.0 / 339200.0,
    22.0 / 525.0,
    -1.0 / 40.0,
];

/// The coefficients d_j of the fourth-order dense output (Hairer, Norsett & Wanner,
/// `dopri5`'s CONTD5; Shampine 1986).
pub(super) const D: [f64; 7] = [
    -12715105075.0 / 11282082432.0,
    0.0,
    87487479700.0 / 32700410799.0,
    -10690763975.0 / 1880347072.0,
    701980252875.0 / 199316789632.0,
    -1453857185.0 / 822651844.0,
    69997945.0 / 29380423.0,
];

/// The dense output of an accepted step from (t, y) of length h (y0 + theta (r1 + (1 -
/// theta) (r2 + theta (r3 + (1 - theta) r4)))).
pub(super) struct Dense {
    r: [Vec<f64>; 5],
}

impl Dense {
    pub(super) fn new(m: usize) -> Dense {
        Dense {
            r: std::array::from_fn(|_| vec![0.0; m]),
        }
    }

    pub(super) fn prepare(&mut self, h: f64, y: &[f64], y_new: &[f64], k: &[Vec<f64>; 7]) {
        for i in 0..y.len() {
            let difference = y_new[i] - y[i];
            let spline = h * k[0][i] - difference;
            self.r[0][i] = y[i];
            self.r[1][i] = difference;
            self.r[2][i] = spline;
            self.r[3][i] = difference - h * k[6][i] - spline;
            self.r[4][i] = h * (0..7).map(|j| D[j] * k[j][i]).sum::<f64>();
        }
    }

    pub(super) fn at(&self, theta: f64, out: &mut [f64]) {
        let rest = 1.0 - theta;
        for i in 0..out.len() {
            let r = &self.r;
            out[i] =
                r[0][i] + theta * (r[1][i] + rest * (r[2][i] + theta * (r[3][i] + rest * r[4][i])));
        }
    }
}
