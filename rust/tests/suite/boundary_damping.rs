//! Boundary dissipation (docs/model.md, Boundary dissipation): each test
//! carries its source - the free damped oscillator q'' + 2 zeta w q' + w^2
//! q = 0, whose state (and so its energy 1/2 M (q'^2 + w^2 q^2)) shrinks by
//! exactly e^(-zeta w T_d) over each damped period T_d = 2 pi / w_d (any
//! vibration text, e.g. Meirovitch, Fundamentals of Vibrations, 2001,
//! sec. 2.8), and the energy balance total + dissipated = E_in.

use super::common::*;

/// One granule on a string kept to its first mode (w_1 = pi sqrt(T/rho)/L
/// = pi): the granule strikes, rebounds, and leaves the mode vibrating
/// freely.
fn single_mode(damping: &str, method: &str, dt: f64, t_end: f64) -> String {
    format!(
        r#"
t_end = {t_end}
[boundary]
kind = "string"
size = [1.0]
density = 1.0
tension = 1.0
modes = [1]
{damping}
[[chains]]
kind = "homogeneous"
granules = 1
heavy_mass = 0.2
velocity = 1.0
[solver]
method = "{method}"
dt = {dt}
[output]
every = 1
"#
    )
}

/// E_b(t + T_d) / E_b(t) over the free vibration after the last contact,
/// against e^(-2 zeta w T_d), for the damping laws that give one zeta.
#[test]
fn single_mode_energy_decays_as_the_free_damped_oscillator() {
    let w = std::f64::consts::PI;
    let rho = 1.0;
    for (keys, zeta) in [
        ("damping_ratio = 0.02", 0.02),
        ("rayleigh = [0.1, 0.0]", 0.1 / (2.0 * w)),
        ("rayleigh = [0.0, 0.02]", 0.02 * w / 2.0),
        ("foundation_damping = 0.2", 0.2 / (2.0 * rho * w)),
        (
            "damping_ratio = 0.01\nrayleigh = [0.05, 0.01]\nfoundation_damping = 0.05",
            0.01 + 0.05 / (2.0 * w) + 0.01 * w / 2.0 + 0.05 / (2.0 * rho * w),
        ),
    ] {
        let wd = w * (1.0 - zeta * zeta).sqrt();
        let td = 2.0 * std::f64::consts::PI / wd;
        for method in ["iterative", "splitting"] {
            // T_d a whole number of steps: E_b(t + T_d) is a table row
            let steps_per = 2000usize;
            let dt = td / steps_per as f64;
            let out = run(&single_mode(keys, method, dt, 12.0 * td));
            let f = col(&out, "interface", "force");
            let eb = col(&out, "energy", "boundary");
            let last = f.iter().rposition(|&x| x != 0.0).expect("a contact");
            assert!(last + 4 * steps_per < eb.len(), "{keys}: contact too long");
            let want = (-2.0 * zeta * w * td).exp();
            let mut worst: f64 = 0.0;
            for i in (last + 1..eb.len() - steps_per).step_by(97) {
                let r = eb[i + steps_per] / eb[i];
                worst = worst.max((r / want - 1.0).abs());
            }
            println!("{keys} ({method}): zeta {zeta:.5}, E ratio per period {want:.6}, worst rel. deviation {worst:.2e}");
            // the free flow is exact in both schemes: rounding only
            assert!(worst < 1e-9, "{keys} {method}: {worst:e}");
            // and the energy is not conserved: it does decay
            assert!(want < 0.9);
        }
    }
}

fn damped_membrane(damping: &str, method: &str, dt: f64, contact: &str) -> String {
    format!(
        r#"
t_end = 40.0
{MEMBRANE_16}
{damping}
[[chains]]
kind = "dimer"
granules = 10
mass_ratio = 0.5
velocity = 1.0
{contact}
[solver]
method = "{method}"
dt = {dt}
[output]
every = 10
"#
    )
}

/// total + dissipated = E_in with the boundary damped: the balance error
/// is the scheme's and falls as dt^2 (the dissipated energy is a trapezoid
/// of the power sum 2 zeta_n w_n M_n q_n'^2, kept apart from the
/// energies), with and without contact damping.
#[test]
fn energy_balance_holds_with_boundary_damping() {
    for (name, damping, method, contact) in [
        (
            "zeta 0.05, iterative",
            "damping_ratio = 0.05",
            "iterative",
            "",
        ),
        (
            "zeta 0.05, splitting",
            "damping_ratio = 0.05",
            "splitting",
            "",
        ),
        (
            "rayleigh + foundation, iterative",
            "rayleigh = [0.02, 0.05]\nfoundation_damping = 0.002",
            "iterative",
            "",
        ),
        (
            "rayleigh + foundation, splitting",
            "rayleigh = [0.02, 0.05]\nfoundation_damping = 0.002",
            "splitting",
            "",
        ),
        (
            "zeta 0.05 + restitution 0.8, iterative",
            "damping_ratio = 0.05",
            "iterative",
            "restitution = 0.8\nrestitution_speed = 1.0",
        ),
    ] {
        let errs: Vec<f64> = [0.02, 0.01]
            .iter()
            .map(|&dt| {
                let out = run(&damped_membrane(damping, method, dt, contact));
                let e_in = out.stat("e_in");
                let d = out.stat("e_dissipated_end");
                assert!(d > 0.02 * e_in, "{name}: too little dissipated ({d})");
                let tot = col(&out, "energy", "total");
                let dis = col(&out, "energy", "dissipated");
                let worst = tot
                    .iter()
                    .zip(dis)
                    .map(|(t, d)| (t + d - e_in).abs() / e_in)
                    .fold(0.0, f64::max);
                assert!(worst <= out.stat("energy_error") * (1.0 + 1e-9));
                // the boundary's share: all of it with elastic contacts, a
                // part (still most: the chain keeps few contacts) with
                // damped ones
                let db = out.stat("e_dissipated_boundary_end");
                let col_db = *col(&out, "energy", "dissipated_boundary").last().unwrap();
                assert_eq!(db, col_db);
                if contact.is_empty() {
                    assert_eq!(db, d, "{name}");
                } else {
                    assert!(db > 0.0 && db < d, "{name}: {db} of {d}");
                }
                println!(
                    "{name} dt {dt}: dissipated {:.4} of E_in, energy_error {:.3e}, at the end {:.3e}",
                    d / e_in,
                    out.stat("energy_error"),
                    out.stat("energy_error_end")
                );
                // at the end, after the boundary has taken and dissipated
                // a third of E_in, the balance still holds to the
                // scheme's error (without the boundary's dissipated energy
                // it would be off by that third)
                assert!(
                    !contact.is_empty()
                        || out.stat("energy_error_end") < 1e-5 * (dt / 0.01).powi(2)
                );
                out.stat("energy_error")
            })
            .collect();
        let order = (errs[0] / errs[1]).log2();
        println!("{name}: order {order:.2}");
        assert!(errs[1] < 1e-3, "{name}: {errs:?}");
        assert!(order > 1.7, "{name}: order {order} ({errs:?})");
    }
}

/// A zero damping is no damping: the same model, bit for bit, as a scene
/// without the key (the reference scene, both modal schemes).
#[test]
fn zero_boundary_damping_is_bitwise_no_damping() {
    let base = edit(&reference_toml(), &[("", "t_end", "8.0")]);
    for method in ["iterative", "splitting"] {
        let plain = edit(&base, &[("solver", "method", &format!("\"{method}\""))]);
        let a = run(&plain);
        for (key, value) in [
            ("damping_ratio", "0.0"),
            ("rayleigh", "[0.0, 0.0]"),
            ("foundation_damping", "0.0"),
        ] {
            let b = run(&edit(&plain, &[("boundary", key, value)]));
            for (table, column) in [
                ("energy", "total"),
                ("energy", "boundary"),
                ("interface", "force"),
            ] {
                let (x, y) = (col(&a, table, column), col(&b, table, column));
                assert_eq!(x.len(), y.len());
                assert!(
                    x.iter().zip(y).all(|(p, q)| p.to_bits() == q.to_bits()),
                    "{method} {key}: {table}.{column} moved"
                );
            }
            assert!(b.table("energy").unwrap().f64("dissipated").is_none());
            assert_eq!(
                a.stat("transmitted_fraction").to_bits(),
                b.stat("transmitted_fraction").to_bits()
            );
        }
    }
}

#[test]
fn boundary_damping_is_refused_where_it_does_not_apply() {
    let base = edit(&reference_toml(), &[("", "t_end", "1.0")]);
    let cases = [
        // a wall has no modes to damp
        (
            on_wall(&base) + "\n",
            "boundary",
            "damping_ratio",
            "0.1",
            "boundary.damping_ratio",
        ),
        (
            base.clone(),
            "boundary",
            "rayleigh",
            "[0.1]",
            "boundary.rayleigh",
        ),
        (
            base.clone(),
            "boundary",
            "damping_ratio",
            "-0.1",
            "boundary.damping_ratio",
        ),
    ];
    for (toml, section, key, value, want) in cases {
        let toml = edit(&toml, &[(section, key, value)]);
        let err = granrs::Scene::from_toml_str(&toml)
            .and_then(|s| granrs::compile(&s).map(|_| ()))
            .expect_err(key);
        assert_eq!(err.key, want, "{key} = {value}: {err}");
    }
    // the exact kernels take no per-frequency damping; a damped kernel
    // summed from modes records no field (its snapshot modes would be
    // undamped)
    for (kernel, field, want) in [
        ("exact", "false", "boundary.damping_ratio"),
        ("modes", "true", "output.field"),
    ] {
        let toml = edit(
            &base,
            &[
                ("boundary", "representation", "\"response\""),
                ("boundary", "kernel", &format!("\"{kernel}\"")),
                ("boundary", "damping_ratio", "0.1"),
                ("solver", "method", "\"iterative\""),
                ("output", "field", field),
            ],
        );
        let err = granrs::Scene::from_toml_str(&toml)
            .and_then(|s| granrs::compile(&s).map(|_| ()))
            .expect_err(kernel);
        assert_eq!(err.key, want, "{kernel}: {err}");
    }
}

/// A damped response boundary (kernel = "modes") against the damped modal
/// run of the same modes: the kernel holds the exact damped modal
/// responses the iterative scheme steps with, so the contact forces agree
/// to the convolution's rounding; its boundary column is the energy the
/// boundary absorbed, i.e. the modal run's stored energy plus what its
/// boundary dissipated (the latter a trapezoid sum, O(dt^2)).
#[test]
fn a_damped_response_kernel_repeats_the_damped_modal_run() {
    for damping in [
        "damping_ratio = 0.05",
        "rayleigh = [0.01, 0.5]\nfoundation_damping = 0.02",
    ] {
        let modal = damped_membrane(damping, "iterative", 0.01, "");
        let response = edit(
            &modal,
            &[
                ("boundary", "representation", "\"response\""),
                ("boundary", "kernel", "\"modes\""),
                ("output", "interface", "true"),
                ("output", "every", "1"),
            ],
        );
        let modal = edit(
            &modal,
            &[("output", "interface", "true"), ("output", "every", "1")],
        );
        let (a, b) = (run(&modal), run(&response));
        let (fa, fb) = (col(&a, "interface", "force"), col(&b, "interface", "force"));
        let top = fa.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let df = fa
            .iter()
            .zip(fb)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
            / top;
        // elastic chains: all of the modal run's loss is the boundary's
        assert_eq!(
            a.stat("e_dissipated_boundary_end"),
            a.stat("e_dissipated_end")
        );
        assert!(
            b.stat("e_dissipated_boundary_end").is_nan(),
            "a response cannot split it"
        );
        let absorbed =
            (a.stat("e_boundary_end") + a.stat("e_dissipated_boundary_end")) / a.stat("e_in");
        let tb = b.stat("transmitted_fraction");
        println!(
            "{damping}: max |F_response - F_modal| / max F = {df:.1e}; transmitted (absorbed) {tb:.7} vs modal stored + dissipated {absorbed:.7}, stored alone {:.7}",
            a.stat("transmitted_fraction")
        );
        assert!(df < 1e-9, "{df:e}");
        assert!((tb - absorbed).abs() < 1e-4, "{tb} vs {absorbed}");
        // the response's balance: chains + absorbed = E_in, to the chain
        // scheme's error (the same Verlet error as the modal run's)
        let (ea, eb) = (a.stat("energy_error"), b.stat("energy_error"));
        println!("energy error: modal {ea:.3e}, response {eb:.3e}");
        assert!(eb < 2.0 * ea + 1e-12, "{eb} vs {ea}");
        assert!(a.stat("e_dissipated_end") > 0.01 * a.stat("e_in"));
        assert_eq!(b.stat("e_dissipated_end"), 0.0, "the chains are elastic");
        let warned = b.stats["warnings"].as_array().unwrap();
        assert!(warned
            .iter()
            .any(|w| w.as_str().unwrap().contains("absorbed")));
    }
}

/// The damped membrane (16 x 16 modes, zeta = 0.05, restitution-free
/// dimer) to t = 20: the final state of every granule, (u, v).
fn damped_final(method: &str, dt: f64) -> (Vec<f64>, f64) {
    let toml = edit(
        &damped_membrane("damping_ratio = 0.05", method, dt, ""),
        &[
            ("", "t_end", "20.0"),
            ("output", "every", "1000000000"),
            ("output", "granules", "true"),
        ],
    );
    let out = run(&toml);
    let (u, v) = (col(&out, "granules", "u"), col(&out, "granules", "v"));
    let n = 10;
    let mut x: Vec<f64> = u[u.len() - n..].to_vec();
    x.extend_from_slice(&v[v.len() - n..]);
    (x, out.stat("energy_error"))
}

/// Every modal method takes boundary damping, each mode stepped by its
/// exact damped flow (backwards in a composition's negative stages) and
/// the order kept: the final state against a graded6 run at dt = 0.01
/// (the source: self-convergence at the scheme's order), and the energy
/// balance total + dissipated - E0 (a trapezoid sum of the dissipated
/// power, so second order whatever the scheme) holds.
#[test]
fn the_high_order_methods_keep_their_order_with_boundary_damping() {
    let (reference, _) = damped_final("graded6", 0.01);
    for (method, dts, min) in [
        ("splitting4", [0.08, 0.04, 0.02], 1.0),
        ("graded4", [0.16, 0.08, 0.04], 3.7),
        ("graded6", [0.16, 0.08, 0.04], 5.5),
    ] {
        let mut errs = Vec::new();
        for dt in dts {
            let (x, e) = damped_final(method, dt);
            let err = x
                .iter()
                .zip(&reference)
                .fold(0.0f64, |a, (p, q)| a.max((p - q).abs()));
            println!("{method} dt {dt}: state error {err:.3e}, energy balance error {e:.3e}");
            assert!(e < 1e-3, "{method} dt {dt}: balance {e}");
            errs.push(err);
        }
        let orders: Vec<f64> = errs.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
        println!("{method} with boundary damping: observed orders {orders:.2?}");
        assert!(orders.iter().all(|&p| p >= min), "{method}: {orders:?}");
    }
    // adaptive (graded6 step doubling) follows its tolerance
    let toml = damped_membrane("damping_ratio = 0.05", "adaptive", 0.1, "")
        .replace("dt = 0.1\n", "tolerance = 1e-10\n");
    let out = run(&edit(&toml, &[("", "t_end", "20.0")]));
    println!(
        "adaptive: energy balance error {:.2e}",
        out.stat("energy_error")
    );
    assert!(out.stat("energy_error") < 1e-4);
}

/// A mode damped so heavily that a composition's backward stage would
/// grow it by more than 100 is refused under the damping key, with the
/// step that keeps it; the forward schemes take it.
#[test]
fn heavy_damping_is_refused_by_the_backward_stages_only() {
    let heavy = edit(
        &reference_toml(),
        &[
            ("boundary", "rayleigh", "[0.0, 500.0]"),
            ("", "t_end", "1.0"),
        ],
    );
    for method in ["splitting4", "graded4", "graded6"] {
        let t = edit(&heavy, &[("solver", "method", &format!("\"{method}\""))]);
        let err = granrs::Scene::from_toml_str(&t)
            .and_then(|s| granrs::compile(&s).map(|_| ()))
            .expect_err(method);
        println!("{method}: {err}");
        assert_eq!(err.key, "boundary.rayleigh", "{method}: {err}");
        assert!(err.to_string().contains("solver.dt <="), "{err}");
    }
    for method in ["iterative", "splitting"] {
        let t = edit(&heavy, &[("solver", "method", &format!("\"{method}\""))]);
        assert!(
            granrs::compile(&granrs::Scene::from_toml_str(&t).unwrap()).is_ok(),
            "{method}"
        );
    }
}

/// The exact response kernel damped at a uniform rate (a viscous
/// foundation, Rayleigh's alpha) against the same boundary's damped modes
/// summed into a kernel: they converge to each other as the mode counts
/// grow (the modal truncation error), below and above the foundation's
/// own frequency; damping per frequency is refused by the exact kernel.
#[test]
fn the_exact_kernel_takes_a_uniform_damping() {
    for damping in [
        "foundation_damping = 0.004",
        "rayleigh = [0.05, 0.0]\nfoundation_damping = 0.02",
    ] {
        let base = edit(
            &damped_membrane(damping, "iterative", 0.02, ""),
            &[
                ("boundary", "representation", "\"response\""),
                ("boundary", "foundation", "0.001"),
                ("", "t_end", "30.0"),
            ],
        );
        let exact_of = |toml: &str| {
            run(&edit(
                &toml.replace("modes = [16, 16]\n", ""),
                &[("boundary", "kernel", "\"exact\"")],
            ))
        };
        let exact = exact_of(&base);
        let mut last = f64::INFINITY;
        for m in [32, 64, 128, 256] {
            let modes = run(&edit(
                &base,
                &[
                    ("boundary", "kernel", "\"modes\""),
                    ("boundary", "modes", &format!("[{m}, {m}]")),
                ],
            ));
            let d = (exact.stat("transmitted_fraction") - modes.stat("transmitted_fraction")).abs();
            println!(
                "{damping}: exact {:.7} vs {m} x {m} modes {:.7} (|d| {d:.1e})",
                exact.stat("transmitted_fraction"),
                modes.stat("transmitted_fraction")
            );
            last = d;
        }
        // the modal truncation error of the fraction is not monotone in the
        // counts (it changes sign), so only the finest set is held to it
        assert!(last < 2e-6, "{last}");
        let undamped = exact_of(&base.replace(damping, ""));
        assert!(
            (undamped.stat("transmitted_fraction") - exact.stat("transmitted_fraction")).abs()
                > 10.0 * last,
            "the damping changes the absorbed energy"
        );
    }
    let refused = edit(
        &damped_membrane("damping_ratio = 0.05", "iterative", 0.02, ""),
        &[
            ("boundary", "representation", "\"response\""),
            ("boundary", "kernel", "\"exact\""),
        ],
    );
    let err = granrs::Scene::from_toml_str(&refused)
        .and_then(|s| granrs::compile(&s).map(|_| ()))
        .expect_err("damping_ratio with the exact kernel");
    assert_eq!(err.key, "boundary.damping_ratio", "{err}");
}

/// A response boundary whose kernel is left open takes a damping the exact
/// kernel cannot (a ratio per mode, Rayleigh's beta; any damping of a
/// plate) by summing its kernel from modes, and says so; an unbounded one
/// has no modes and refuses it under the damping key; a preset with the
/// representation open keeps such a boundary on its modes.
#[test]
fn a_response_boundary_left_open_sums_a_damped_kernel_from_modes() {
    let response = |damping: &str, extra: &[(&str, &str, &str)]| {
        let mut edits = vec![("boundary", "representation", "\"response\"")];
        edits.extend_from_slice(extra);
        edit(&damped_membrane(damping, "iterative", 0.02, ""), &edits)
    };
    for damping in ["damping_ratio = 0.05", "rayleigh = [0.0, 0.5]"] {
        let (model, _) =
            granrs::compile(&granrs::Scene::from_toml_str(&response(damping, &[])).unwrap())
                .unwrap_or_else(|e| panic!("{damping}: {e}"));
        assert_eq!(model.boundary.kind_name(), "response", "{damping}");
        let why = model.representation_choice.unwrap_or_default();
        assert!(why.contains("summed from modes"), "{damping}: {why}");
        // with a uniform rate only, the kernel stays exact and says nothing
        let uniform = response("foundation_damping = 0.02", &[]).replace("modes = [16, 16]\n", "");
        let (model, _) = granrs::compile(&granrs::Scene::from_toml_str(&uniform).unwrap()).unwrap();
        assert_eq!(model.representation_choice, None);
    }
    let unbounded = response("damping_ratio = 0.05", &[("boundary", "unbounded", "true")])
        .replace("size = [40.0, 40.0]\n", "")
        .replace("modes = [16, 16]\n", "");
    let err = granrs::Scene::from_toml_str(&unbounded)
        .and_then(|s| granrs::compile(&s).map(|_| ()))
        .expect_err("an unbounded boundary has no modes to damp");
    assert_eq!(err.key, "boundary.damping_ratio", "{err}");
    assert!(err.message.contains("unbounded"), "{err}");
    let preset = edit(
        &damped_membrane("damping_ratio = 0.05", "iterative", 0.02, "")
            .replace("modes = [16, 16]\n", "")
            .replace(
                "method = \"iterative\"\ndt = 0.02\n",
                "accuracy = \"fast\"\n",
            ),
        &[],
    );
    let (model, _) = granrs::compile(&granrs::Scene::from_toml_str(&preset).unwrap()).unwrap();
    assert_eq!(model.boundary.kind_name(), "modal");
    let why = model.representation_choice.unwrap_or_default();
    assert!(why.contains("boundary.damping_ratio"), "{why}");
}
