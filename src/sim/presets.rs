//! The presets of SPEC 3: the paper's two examples, as runnable, as printed, and from a
//! non-zero initial error (the finite-time claim exercised).

use serde_json::{json, Value};

/// A preset: its name, a one-line description and its full spec.
pub struct Preset {
    pub name: &'static str,
    pub description: &'static str,
}

/// Every preset, in the order the command line and the API list them.
pub const PRESETS: &[Preset] = &[
    Preset {
        name: "example1",
        description:
            "Example 1, eq. (82), with the paper's gains; x(0) = (0, 0); noise intensity 0.1",
    },
    Preset {
        name: "example1-printed",
        description:
            "Example 1 exactly as printed: x(0) = (0.5, 0.5), intensity 1 (infeasible: z2(0) > kb2)",
    },
    Preset {
        name: "example2",
        description:
            "Example 2, the single-link manipulator of eq. (90); x(0) = (0, 0); intensity 1",
    },
    Preset {
        name: "example2-printed",
        description: "Example 2 as printed: x(0) = (0.5, 0.5) (infeasible: z2(0) > kb2)",
    },
    Preset {
        name: "example1-transient",
        description: "Example 1 from x(0) = (0.2, -1.5) (z1(0) = 0.2) to t = 10 s, before the \
                      fault: settling to |z1| < 0.1 for 2 s",
    },
    Preset {
        name: "example2-transient",
        description: "Example 2 from x(0) = (0.2, -1.5) (z1(0) = 0.2) to t = 10 s, before the \
                      fault: settling to |z1| < 0.1 for 2 s",
    },
];

/// The initial state of the transient presets: z1(0) = 0.2 (y_d(0) = 0) and z2(0) inside
/// kb2 (the pre-flight of SPEC 2.7 checks it).
const TRANSIENT_X0: [f64; 2] = [0.2, -1.5];

/// The transient presets' changes to a runnable one: the start, a horizon that ends at the
/// fault onset, and a settling band above the noise floor of |z1| (0.05 is not reached
/// under the presets' noise) with a dwell of 2 s.
fn transient(mut spec: Value) -> Value {
    let sim = &mut spec["sim"];
    sim["x0"] = json!(TRANSIENT_X0);
    sim["t_end"] = json!(10.0);
    sim["settling_band"] = json!(0.1);
    sim["settling_dwell"] = json!(2.0);
    spec
}

/// The paper's controller for both examples (Section 4, Examples 1 and 2).
fn paper_controller() -> Value {
    json!({
        "beta": 118.0 / 121.0,
        "lambda": [6.0, 4.0],
        "sigma": [0.01, 0.01],
        "gamma": [0.3, 0.3],
        "kb": [1.1, 1.74],
        "theta0": [0.0, 0.0],
        "networks": [
            {"inputs": ["x1", "yd"], "width": 2.0, "grid": {"lo": -5.0, "hi": 5.0, "per_axis": 7}},
            {"inputs": ["x1", "x2", "theta1"], "width": 2.0, "grid": {"lo": -5.0, "hi": 5.0, "per_axis": 7}}
        ]
    })
}

/// The actuator of eqs. (83)/(91): fault from t = 10 s and the paper's hysteresis.
fn paper_actuator() -> Value {
    json!({
        "hysteresis": {"model": "backlash_like", "alpha": 1.0, "c": 3.1635, "b1": 0.345, "rho0": 0.0},
        "fault": {"onset": 10.0, "effectiveness": "0.2 + 0.8*exp(-0.2*t)",
                  "bias": "cos(x1)^2*x2", "hysteresis_before_onset": false}
    })
}

/// Time stepping of the runnable presets: a sampled-data controller at 1 ms (the step
/// of the paper's figures) and `rk4` at dt = control_dt. A convergence study (SPEC 6.3) on
/// 20 paired paths puts the discretisation error of both indices at dt = 1 ms below 0.1 %
/// for both examples (Euler–Maruyama needs dt = control_dt / 16 for 0.5 %); see docs/STUDIES.md.
fn sim(x0: [f64; 2]) -> Value {
    json!({"t_end": 50.0, "dt": 0.001, "control_dt": 0.001, "sample_dt": 0.01, "x0": x0,
           "scheme": "rk4", "on_state_violation": "record", "settling_band": 0.05})
}

/// The full spec of a preset, or None for an unknown name.
pub fn preset(name: &str) -> Option<Value> {
    let example1 = |x0: [f64; 2], intensity: f64| {
        json!({
            "plant": {"model": "example1"},
            "reference": {"offset": 0.0, "sines": [
                {"amplitude": 0.6, "frequency": 0.5, "phase": 0.0},
                {"amplitude": 0.5, "frequency": 1.0, "phase": 0.0}
            ]},
            "constraints": {"kc": [1.5, 2.0]},
            "controller": paper_controller(),
            "actuator": paper_actuator(),
            "noise": {"intensity": intensity, "seed": 1, "channels": "shared"},
            "sim": sim(x0)
        })
    };
    let example2 = |x0: [f64; 2]| {
        json!({
            "plant": {"model": "manipulator", "mass": 1.0, "length": 0.25, "gravity": 9.8, "damping": 0.0},
            "reference": {"offset": 0.0, "sines": [{"amplitude": 1.0, "frequency": 1.0, "phase": 0.0}]},
            "constraints": {"kc": [1.5, 1.5]},
            "controller": paper_controller(),
            "actuator": paper_actuator(),
            "noise": {"intensity": 1.0, "seed": 1, "channels": "shared"},
            "sim": sim(x0)
        })
    };
    Some(match name {
        "example1" => example1([0.0, 0.0], 0.1),
        "example1-printed" => example1([0.5, 0.5], 1.0),
        "example2" => example2([0.0, 0.0]),
        "example2-printed" => example2([0.5, 0.5]),
        "example1-transient" => transient(example1([0.0, 0.0], 0.1)),
        "example2-transient" => transient(example2([0.0, 0.0])),
        _ => return None,
    })
}

/// The preset names joined for error messages.
pub fn preset_names() -> String {
    PRESETS
        .iter()
        .map(|p| p.name)
        .collect::<Vec<_>>()
        .join(", ")
}
