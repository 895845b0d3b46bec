//! Compiling a scene: the validated scene (what the user wrote) becomes the
//! immutable, scaled `Model` (what is simulated) and the `Solver` (how it
//! is integrated), and the run's resource plan is checked before anything
//! large is allocated (`plan`).

use crate::boundary::{self, Modal, ModeSelection};
use crate::chain::{chain_params, ChainParams};
use crate::contact::{contact_time, peak_overlap};
use crate::error::SceneError;
use crate::excitation::Drive;
use crate::medium::{self, Geometry, Medium, Part};
use crate::model::{BoundaryModel, ChainModel, Model, OutputPlan, ResponseBoundary};
use crate::precompression::{modal_static, static_energy, static_overlap};
use crate::scene::{
    default_load, Accuracy, BoundaryKind, BoundarySpec, Flexible, KernelSource, Load,
    Representation, Scene, Units, MAX_MODES,
};
use crate::solver::Solver;
use crate::units::{shown, UnitScale};

fn scale_of(scene: &Scene, chains: &[ChainParams]) -> UnitScale {
    if scene.units == Units::Scaled {
        return UnitScale::IDENTITY;
    }
    let c0 = &chains[0];
    let m_ref = c0.masses.iter().cloned().fold(0.0, f64::max);
    let k_ref =
        c0.k.first()
            .copied()
            .unwrap_or(if c0.k_b > 0.0 { c0.k_b } else { 1.0 });
    UnitScale::from_reference(m_ref, k_ref, excitation_speed(scene, chains))
}

/// The scene's speed scale: the largest impact velocity (as before the
/// excitation keys), or of any granule, striker, or impulse / m_0 of a
/// drive; for a precompression alone, the static overlap times the
/// contact's linear frequency.
fn excitation_speed(scene: &Scene, chains: &[ChainParams]) -> f64 {
    let mut v = scene.max_velocity();
    for c in chains {
        v = v.max(chain_speed(c));
    }
    v
}

fn chain_speed(c: &ChainParams) -> f64 {
    let mut v: f64 = 0.0;
    if let Some(vs) = &c.velocities {
        v = vs.iter().fold(v, |a, x| a.max(x.abs()));
    }
    let drive = Drive {
        f0: 0.0,
        pulse: c.pulse,
        table: c.force_table.clone(),
    };
    v = v.max((drive.impulse() / c.masses[0]).abs());
    if v == 0.0 && c.precompression > 0.0 {
        let k = c.k.first().copied().unwrap_or(c.k_b);
        let d0 = (c.precompression / k).powf(2.0 / 3.0);
        v = d0 * (1.5 * k * d0.sqrt() / c.masses[0]).sqrt();
    }
    v
}

/// Fastest contact of the scene: every contact kind at twice the largest
/// impact speed (a light granule can leave a collision at up to 2 V0).
fn fastest_contact(chains: &[ChainParams], v_max: f64) -> f64 {
    let v = 2.0 * v_max;
    let mut t = f64::INFINITY;
    for c in chains {
        if c.precompression > 0.0 {
            // half a period of each linearised contact, mu d'' = -(3/2) k
            // d0^(1/2) d: the shortest time a precompressed contact resolves
            let lin = |mu: f64, k: f64| {
                let d0 = (c.precompression / k).powf(2.0 / 3.0);
                std::f64::consts::PI * (mu / (1.5 * k * d0.sqrt())).sqrt()
            };
            for (i, &k) in c.k.iter().enumerate() {
                let (a, b) = (c.masses[i], c.masses[i + 1]);
                t = t.min(lin(a * b / (a + b), k));
            }
            if c.k_b > 0.0 {
                t = t.min(lin(*c.masses.last().unwrap(), c.k_b));
            }
        }
        for (i, &k) in c.k.iter().enumerate() {
            let (a, b) = (c.masses[i], c.masses[i + 1]);
            t = t.min(contact_time(a * b / (a + b), v, k));
        }
        if c.k_b > 0.0 {
            t = t.min(contact_time(*c.masses.last().unwrap(), v, c.k_b));
        }
    }
    t
}

/// Compile a scene into its model and the solver it asks for. A response
/// path the preset chose but that refuses the compiled scene (overlapping
/// load patches, a kernel that cannot be built or kept in memory) gives way
/// to the mode set, and the model says why.
pub fn compile(scene: &Scene) -> Result<(Model, Solver), SceneError> {
    match compile_as(scene) {
        Err(e) if scene.response_chosen() => {
            let mut modal = scene.clone();
            modal.refuse_response(&e);
            compile_as(&modal)
        }
        done => done,
    }
}

fn compile_as(scene: &Scene) -> Result<(Model, Solver), SceneError> {
    let mut model = compile_model(scene)?;
    let solver = Solver::for_scene(scene, &model)?;
    if let (BoundaryModel::Modal(set), true) = (&model.boundary, solver.mollify) {
        let lost = crate::boundary::mollifier::filtered_compliance(set, solver.dt);
        if lost > 0.01 {
            // the step at which the filter keeps 99% of the compliance
            let mut h = solver.dt;
            while h > 0.0 && crate::boundary::mollifier::filtered_compliance(set, h) > 0.01 {
                h *= 0.5;
            }
            model.warnings.push(format!(
                "solver.mollify takes the boundary modes faster than the step out of the contact, and they hold {:.0}% of its static compliance: the boundary acts stiffer than it is (too little energy transmitted). Use method = \"iterative\" (implicit contact, any step) or a step of at most {}",
                100.0 * lost,
                shown(h, model.scale.time, "s", model.units)
            ));
        }
    }
    check_backward_growth(scene, &model, &solver)?;
    crate::plan::check(scene, &model, &solver)?;
    Ok((model, solver))
}

/// Largest growth a damped mode may take in a composition's backward stage
/// (e^(lambda |tau|), lambda its fastest decay rate): 100.
const MAX_BACKWARD_GROWTH: f64 = 100.0;

/// A damped boundary under a composition with a backward stage (Yoshida's
/// 1 - 2 w1 = -1.70 of `splitting4`, Suzuki's 1 - 4p = -0.66 of `graded4`,
/// Kahan-Li's -0.31 drift of `graded6`): the exact damped flow runs
/// backwards there and grows by e^(lambda |tau|). The composition is exact
/// for the free flow and of its order for the coupled one as long as that
/// growth stays moderate; a mode damped so heavily that it exceeds
/// `MAX_BACKWARD_GROWTH` within the nominal step would amplify the kicks
/// (and rounding) it carries, so the scene is refused with the step that
/// keeps it (the forward schemes, `iterative` and `splitting`, take any).
/// Modes the mollifier takes out of the coupling are never kicked and not
/// counted.
fn check_backward_growth(scene: &Scene, model: &Model, solver: &Solver) -> Result<(), SceneError> {
    use crate::boundary::mollifier::mollifier;
    use crate::scene::Method;
    use crate::scheme::splitting::{dkd, kahan_li6, suzuki5, yoshida};
    let BoundaryModel::Modal(set) = &model.boundary else {
        return Ok(());
    };
    if set.gamma.is_empty() {
        return Ok(());
    }
    let most_negative = |f: &[f64]| f.iter().fold(0.0f64, |m, &x| m.max(-x));
    let back = match solver.method {
        Method::Iterative | Method::Splitting => return Ok(()),
        Method::Splitting4 => most_negative(&yoshida()),
        Method::Graded4 => most_negative(&suzuki5()),
        Method::Graded6 => most_negative(&dkd(&kahan_li6()).0),
        Method::Adaptive => most_negative(&yoshida()).max(most_negative(&dkd(&kahan_li6()).0)),
    };
    let h = solver.dt;
    let mut lambda: f64 = 0.0;
    for (k, (&w, &g)) in set.omega.iter().zip(&set.gamma).enumerate() {
        let coupled = !solver.mollify || set.phi.iter().any(|p| p[k] * mollifier(w * h) != 0.0);
        if coupled {
            let sigma = 0.5 * g;
            lambda = lambda.max(sigma + (sigma * sigma - w * w).max(0.0).sqrt());
        }
    }
    let growth = (lambda * back * h).exp();
    if growth <= MAX_BACKWARD_GROWTH {
        return Ok(());
    }
    let f = scene.boundary.flexible().expect("a modal boundary");
    let key = f.damping_key().unwrap_or("boundary.damping_ratio");
    let (t, units) = (model.scale.time, model.units);
    let safe = MAX_BACKWARD_GROWTH.ln() / (lambda * back);
    Err(SceneError::new(
        key,
        format!(
            "damps a coupled mode at a rate {} so fast that the backward stage of {} ({back:.2} of the step) grows it by {growth:.1e} (at most {MAX_BACKWARD_GROWTH}): use solver.method = \"iterative\" or \"splitting\" (forward stages only), or solver.dt <= {}",
            shown(lambda, 1.0 / t, "1/s", units),
            solver.method.name(),
            shown(safe, t, "s", units),
        ),
    ))
}

/// The problem alone: what is simulated, in scaled units, holding only what
/// the scene needs.
pub fn compile_model(scene: &Scene) -> Result<Model, SceneError> {
    let raw: Vec<ChainParams> = scene
        .chains
        .iter()
        .enumerate()
        .map(|(i, c)| chain_params(c, i, scene))
        .collect::<Result<_, _>>()?;
    let s = scale_of(scene, &raw);
    if scene.max_velocity() == 0.0 {
        // excited by a drive, velocities or a precompression alone: their
        // speed must set a usable unit scale (an impact velocity always did)
        let ok = |x: f64| x.is_finite() && x > 0.0;
        if !(ok(s.time) && ok(s.length) && ok(s.velocity())) {
            return Err(SceneError::new(
                "chains.0.velocity",
                "the scene's excitation (velocities, striker, pulse, force_table or precompression) is too weak or too strong to set the unit scale",
            ));
        }
    }
    let (lu, vu, ku) = (s.length, s.velocity(), s.hertz());

    let mut chains = Vec::new();
    let (mut mass, mut k, mut gap) = (Vec::new(), Vec::new(), Vec::new());
    let mut contacts: Vec<Vec<f64>> = Vec::new();
    let (mut alpha, mut drives) = (Vec::new(), Vec::new());
    let mut e_static = 0.0;
    let mut f0s = Vec::with_capacity(raw.len());
    for c in raw.iter() {
        chains.push(ChainModel {
            offset: mass.len(),
            len: c.masses.len(),
            velocity: c.velocity / vu,
            velocities: c
                .velocities
                .as_ref()
                .map(|v| v.iter().map(|x| x / vu).collect()),
        });
        mass.extend(c.masses.iter().map(|m| m / s.mass));
        k.extend(c.k.iter().map(|x| x / ku));
        k.push(c.k_b / ku);
        let f0 = c.precompression / s.force();
        f0s.push(f0);
        if f0 > 0.0 {
            // u is measured from the static configuration: each contact
            // starts at its static overlap (F0/k)^(2/3) (`precompression`)
            let n0 = gap.len();
            gap.extend(c.gaps.iter().map(|g| g / lu));
            gap.push(c.g_b / lu);
            for (i, g) in gap[n0..].iter_mut().enumerate() {
                let ki = k[n0 + i];
                *g -= static_overlap(f0, ki);
                e_static += static_energy(f0, ki);
            }
        } else {
            gap.extend(c.gaps.iter().map(|g| g / lu));
            gap.push(c.g_b / lu);
        }
        contacts.push(c.at.iter().map(|x| x / lu).collect());
        // the boundary contact takes its own law, the chain's unless given
        // (docs/model.md, Contact dissipation)
        let a = c.alpha * vu;
        alpha.extend(std::iter::repeat_n(a, c.masses.len() - 1));
        alpha.push(c.alpha_b * vu);
        drives.push(Drive {
            f0,
            pulse: c.pulse.map(|(a, t)| (a / s.force(), t / s.time)),
            table: c
                .force_table
                .iter()
                .map(|&(t, f)| (t / s.time, f / s.force()))
                .collect(),
        });
    }
    let damping = alpha.iter().any(|&a| a > 0.0).then_some(alpha);
    let drives = drives
        .iter()
        .any(|d| *d != Drive::default())
        .then_some(drives);
    let scaled: Vec<ChainParams> = raw
        .iter()
        .zip(&chains)
        .map(|(c, cm)| ChainParams {
            masses: mass[cm.range()].to_vec(),
            k: k[cm.offset..cm.last()].to_vec(),
            k_b: k[cm.last()],
            ..c.clone()
        })
        .collect();
    let v_max = chains
        .iter()
        .zip(&raw)
        .map(|(c, r)| c.velocity.max(chain_speed(r) / vu))
        .fold(0.0, f64::max);
    let t_contact = fastest_contact(&scaled, v_max);

    let mut load = None;
    let mut patch = 0.0;
    let mut contact_compliance = f64::INFINITY;
    let mut mode_residual = None;
    // the preset's rule for counts given explicitly, to warn of counts below it
    let mut rule_of_given = None;
    let boundary = match &scene.boundary {
        BoundarySpec::Free => BoundaryModel::Free,
        BoundarySpec::Wall(_) => BoundaryModel::Wall,
        spec => {
            let b = spec.flexible().expect("a flexible boundary");
            let kind = spec.kind();
            let size: Vec<f64> = b.size.iter().flatten().map(|x| x / lu).collect();
            let kf = b.foundation.unwrap_or(0.0);
            let rho = b.density;
            let medium = match spec {
                BoundarySpec::Membrane(_) => Medium::Membrane {
                    tension: b.tension.expect("validated") / s.line_tension(),
                    density: rho / s.areal_density(),
                    foundation: kf / s.areal_foundation(),
                },
                BoundarySpec::Plate(_) => Medium::Plate {
                    bending: b.bending_stiffness.expect("validated") / s.bending(),
                    density: rho / s.areal_density(),
                    foundation: kf / s.areal_foundation(),
                },
                _ => Medium::String {
                    tension: b.tension.expect("validated") / s.force(),
                    density: rho / s.line_density(),
                    foundation: kf / s.line_foundation(),
                },
            };
            let stiffness_key = if kind == BoundaryKind::Plate {
                "boundary.bending_stiffness"
            } else {
                "boundary.tension"
            };
            let l = b.load.unwrap_or(default_load(kind));
            load = Some(l);
            if l == Load::Disk {
                patch = match b.patch_radius {
                    Some(a) => a / lu,
                    None => default_patch_radius(&raw, &scaled, &chains, lu, vu)?,
                };
                if !b.is_unbounded() {
                    check_patch_inside(&contacts, &size, patch, lu, scene.units)?;
                }
            }
            contact_compliance = boundary_contact_compliance(
                &raw,
                &scaled,
                &chains,
                vu,
                medium.point_mobility(),
                t_contact,
            );
            let set = if b.uses_modes() {
                let modal = boundary::of_medium(&medium, &size);
                check_frequencies(modal.as_ref(), &size, stiffness_key, s.time, scene.units)?;
                let contact = ContactScales {
                    time: t_contact,
                    compliance: contact_compliance,
                };
                let rule = || {
                    preset_modes(
                        scene.solver.accuracy(),
                        modal.as_ref(),
                        kind,
                        l,
                        patch,
                        &contact,
                    )
                };
                let sel = match (&b.modes, b.omega_max) {
                    (Some(m), _) => {
                        if has_mode_rule(kind, l) {
                            rule_of_given = Some(rule());
                        }
                        ModeSelection::Counts(m.iter().map(|&x| x as usize).collect())
                    }
                    (None, Some(w)) => omega_max_modes(modal.as_ref(), w * s.time)?,
                    (None, None) => rule()?,
                };
                let counts = match &sel {
                    ModeSelection::Counts(c) if kind != BoundaryKind::Membrane => Some(c),
                    _ => None,
                };
                if let Some(c) = counts {
                    // the counts keep every mode up to the least of c pi / L
                    let k = c
                        .iter()
                        .zip(&size)
                        .map(|(&n, l)| n as f64 * std::f64::consts::PI / l)
                        .fold(f64::INFINITY, f64::min);
                    mode_residual = Some(
                        boundary::residual_compliance(modal.as_ref(), l, patch, k)
                            / contact_compliance,
                    );
                }
                let mut set = boundary::build_modal_set(
                    modal.as_ref(),
                    &sel,
                    &contacts,
                    l,
                    patch,
                    b.drop_unexcited.unwrap_or(true),
                );
                if b.merge_degenerate.unwrap_or(true) && !scene.output.field {
                    boundary::merge_degenerate(&mut set);
                }
                // after the merge: a mode's damping depends on its frequency
                // alone, so folded modes share it
                set.gamma = modal_damping(b, &set.omega, s.time, scene.units)?;
                if set.is_empty() {
                    let key = if b.omega_max.is_some() {
                        "boundary.omega_max"
                    } else {
                        "chains.0.at"
                    };
                    return Err(SceneError::new(
                        key,
                        format!(
                            "no mode is excited at the contact points (considered {}): raise the mode count or omega_max, or move the contact",
                            set.considered
                        ),
                    ));
                }
                Some(set)
            } else {
                medium.check().map_err(|e| {
                    let key = match e.part {
                        Part::Stiffness => stiffness_key,
                        Part::Density => "boundary.density",
                        Part::Foundation => "boundary.foundation",
                    };
                    SceneError::new(key, e.message)
                })?;
                None
            };
            match (b.kernel(), set) {
                (None, Some(set)) => BoundaryModel::Modal(set),
                (_, modes) => {
                    if l == Load::Point && kind != BoundaryKind::String && modes.is_none() {
                        return Err(SceneError::new(
                            "boundary.load",
                            format!(
                                "the exact kernel of a {} is built for disk loads (a point force on a membrane has an infinite driving-point response): set load = \"disk\"",
                                kind.name()
                            ),
                        ));
                    }
                    let geometry = Geometry {
                        size: (!b.is_unbounded()).then(|| size.clone()),
                        contacts: contacts.clone(),
                        patch_radius: if l == Load::Disk { patch } else { 0.0 },
                    };
                    // the closed-form responses of two disks hold for disks
                    // apart (a mode sum takes any)
                    if modes.is_none() && medium.dims() == 2 {
                        check_patches_apart(&geometry, lu, scene.units)?;
                    }
                    // a field needs modes: the run's own when its kernel is
                    // summed from them, else those the grid resolves (the
                    // field is then exact in every mode it shows)
                    let field_modes = match (&scene.output.field, &modes) {
                        (false, _) => None,
                        (true, Some(set)) => Some(Box::new(set.clone())),
                        (true, None) => {
                            let grid = scene.output.field_grid(size.len());
                            let counts = grid.iter().map(|&g| g.saturating_sub(1).max(1)).collect();
                            let set = boundary::build_modal_set(
                                boundary::of_medium(&medium, &size).as_ref(),
                                &ModeSelection::Counts(counts),
                                &contacts,
                                l,
                                patch,
                                true,
                            );
                            Some(Box::new(set))
                        }
                    };
                    // a kernel summed from modes carries their damping; the
                    // exact one only a uniform rate (the scene refuses others)
                    let damping = if modes.is_none() {
                        0.5 * modal_damping(b, &[0.0], s.time, scene.units)?
                            .first()
                            .copied()
                            .unwrap_or(0.0)
                    } else {
                        0.0
                    };
                    BoundaryModel::Response(ResponseBoundary {
                        medium,
                        geometry,
                        modes,
                        field_modes,
                        damping,
                    })
                }
            }
        }
    };

    let mut warnings: Vec<String> = Vec::new();
    if let Some(key) = scene.boundary.flexible().and_then(|f| {
        (f.representation() == Representation::Response)
            .then(|| f.damping_key())
            .flatten()
    }) {
        warnings.push(format!(
            "{key} on a response boundary: the energy table's boundary column and transmitted_fraction hold the energy the boundary absorbed (stored plus dissipated in it); a response keeps no modal state to tell them apart (docs/model.md, Boundary dissipation)"
        ));
    }
    // explicit counts below what the scene's preset would keep: the
    // truncation error is then larger than the preset's measured one
    if let (Some(counts), Some(rule)) = (
        scene.boundary.flexible().and_then(|f| f.modes.as_ref()),
        rule_of_given,
    ) {
        let preset = scene.solver.accuracy().name();
        match rule {
            Ok(ModeSelection::Counts(rule)) => {
                if counts.iter().zip(&rule).any(|(&c, &r)| (c as usize) < r) {
                    warnings.push(format!(
                        "boundary.modes = {counts:?} is below the {preset} preset's rule ({rule:?} for this scene): the mode truncation error is larger than that preset's (docs/accuracy.md); raise the counts or leave them to the preset"
                    ));
                }
            }
            // the rule asks more modes than any run keeps (a membrane's
            // patch tiny against it), so it says nothing of these counts'
            // error - the same warning as a scene under the rule, with the
            // way to measure it
            Err(_) => warnings.push(format!(
                "boundary.modes = {counts:?}: the mode truncation error is not known from the {preset} preset's rule, which asks more than {MAX_MODES} modes here; measure it with --check-accuracy (twice the counts)"
            )),
            Ok(_) => {}
        }
    }
    let o = &scene.output;
    if let Some(nb) = o.breather_granules {
        if let Some((c, ch)) = chains
            .iter()
            .enumerate()
            .find(|(_, ch)| nb as usize > ch.len)
        {
            // the window would be cut to the chain: not the n_b asked for
            return Err(SceneError::new(
                "output.breather_granules",
                format!(
                    "= {nb}: chain {c} has {} granules, and n_b counts granules of each chain",
                    ch.len
                ),
            )
            .with_allowed(format!("1 to {}", ch.len)));
        }
    }
    let output = OutputPlan {
        every: o.every as u64,
        energy: o.energy,
        interface: o.interface.unwrap_or(true) && !matches!(boundary, BoundaryModel::Free),
        granules: o.granules,
        field: if o.field {
            Some((o.field_grid(scene.boundary.dims()), o.field_every()))
        } else {
            None
        },
        breather_granules: o
            .breather_granules
            .unwrap_or(crate::scene::DEFAULT_BREATHER_GRANULES) as usize,
        max_memory: o.max_memory(),
    };
    let static_boundary = match &boundary {
        BoundaryModel::Modal(set) => modal_static(set, &f0s),
        BoundaryModel::Response(rb) => response_static(rb, &f0s)?,
        _ => None,
    };
    if let Some(st) = &static_boundary {
        e_static += st.energy;
    }
    let inv_mass = mass.iter().map(|m| 1.0 / m).collect();
    Ok(Model {
        name: scene.name.clone(),
        units: scene.units,
        scale: s,
        t_end: scene.t_end / s.time,
        chains,
        mass,
        inv_mass,
        k,
        gap,
        boundary,
        output,
        contact_time: t_contact,
        contact_compliance,
        mode_residual,
        patch_radius: patch,
        load,
        warnings,
        representation_choice: scene.boundary.flexible().and_then(|f| {
            let kernel =
                (f.kernel.is_none() && f.kernel() == Some(KernelSource::Modes)).then(|| {
                    format!(
                        "the kernel summed from modes: the exact kernel does not take {}",
                        f.modal_kernel_needed().unwrap_or("this damping")
                    )
                });
            match (f.chosen.as_ref().map(|c| c.1.clone()), kernel) {
                (Some(c), Some(k)) => Some(format!("{c}; {k}")),
                (c, k) => c.or(k),
            }
        }),
        damping,
        drives,
        e_static,
        static_boundary,
    })
}

/// A precompressed response boundary at its static deflection: the static
/// limit of its kernel (the mode sum of `kernel = "modes"`, else the static
/// Green's function of the actual medium averaged over the patches,
/// `response::statics`). An unbounded medium without a static limit is
/// refused under the first precompressed chain's key.
fn response_static(
    rb: &ResponseBoundary,
    f0: &[f64],
) -> Result<Option<crate::precompression::StaticDeflection>, SceneError> {
    if let Some(set) = &rb.modes {
        return Ok(modal_static(set, f0));
    }
    let Some(first) = f0.iter().position(|&f| f > 0.0) else {
        return Ok(None);
    };
    let (c, _) = crate::response::statics::static_compliance(&rb.medium, &rb.geometry)
        .map_err(|why| SceneError::new(format!("chains.{first}.precompression"), why))?;
    let n = f0.len();
    let w: Vec<f64> = (0..n)
        .map(|i| (0..n).map(|j| c[i * n + j] * f0[j]).sum())
        .collect();
    let energy = 0.5 * f0.iter().zip(&w).map(|(f, w)| f * w).sum::<f64>();
    Ok(Some(crate::precompression::StaticDeflection {
        modes: crate::boundary::ModalState::zeros(0),
        w,
        energy,
    }))
}

/// 2 zeta_n w_n of every mode (scaled), summed over the boundary's damping
/// keys: damping ratio 2 zeta w, Rayleigh alpha + beta w^2, a viscous
/// foundation c_f / rho (docs/model.md, Boundary dissipation). Empty when
/// the boundary does not dissipate (all of them absent or zero), so that
/// the model is then exactly the undamped one.
fn modal_damping(
    b: &Flexible,
    omega: &[f64],
    time: f64,
    units: Units,
) -> Result<Vec<f64>, SceneError> {
    let zeta = b.damping_ratio.unwrap_or(0.0);
    let (ra, rb) = match b.rayleigh.as_deref() {
        Some([a, b]) => (a * time, b / time),
        _ => (0.0, 0.0),
    };
    let cf = b.foundation_damping.unwrap_or(0.0) / b.density * time;
    for (key, x) in [
        ("boundary.rayleigh", ra),
        ("boundary.rayleigh", rb),
        ("boundary.foundation_damping", cf),
    ] {
        if !(x.is_finite() && x < 1e200) {
            return Err(SceneError::new(
                key,
                "is out of the representable range in the scene's time unit",
            ));
        }
    }
    if zeta == 0.0 && ra == 0.0 && rb == 0.0 && cf == 0.0 {
        return Ok(Vec::new());
    }
    let gamma: Vec<f64> = omega
        .iter()
        .map(|&w| 2.0 * zeta * w + ra + rb * w * w + cf)
        .collect();
    if let Some(g) = gamma.iter().find(|g| !(g.is_finite() && **g < 1e200)) {
        return Err(SceneError::new(
            b.damping_key().unwrap_or("boundary.damping_ratio"),
            format!(
                "makes a mode's damping rate 2 zeta w = {} overflow",
                shown(*g, 1.0 / time, "1/s", units)
            ),
        ));
    }
    Ok(gamma)
}

/// Largest kept wavenumber times the disk radius of each preset, when the
/// scene leaves the mode set to it: the disk-load transmitted fraction of the
/// reference scene is then within ~1e-3, ~1e-5 and ~1e-6 of its mode limit
/// (docs/accuracy.md, benchmarks/mode_convergence.py).
pub const KAPPA_A_FAST: f64 = 6.0;
pub const KAPPA_A_BALANCED: f64 = 11.0;
pub const KAPPA_A_REFERENCE: f64 = 23.0;

/// w Tc of the slowest mode a plate or string preset leaves out (Tc the
/// fastest contact): a period shorter than any contact. Below it a mode is
/// still driven in time with the contact, and its static compliance no
/// longer measures its effect (the scaled plate's share factor 0.32 at
/// w Tc = 3.6 rose to 0.9 at 1.8).
pub const LEFT_OUT_OMEGA_TC: f64 = 2.0 * std::f64::consts::PI;

/// The boundary contact as the mode rule of a plate or string weighs what
/// it leaves out (scaled): the fastest contact's duration, and the
/// compliance against which a left-out static compliance R is an error
/// (`boundary_contact_compliance`).
pub struct ContactScales {
    pub time: f64,
    pub compliance: f64,
}

/// Whether the preset chooses this boundary's modes: a membrane's rule is
/// its disk's (a point force's compliance diverges there); a plate's and a
/// string's converge under any load.
fn has_mode_rule(kind: BoundaryKind, load: Load) -> bool {
    kind != BoundaryKind::Membrane || load == Load::Disk
}

/// The counts of a preset. A membrane keeps its modes up to the disk's
/// kappa_max (`KAPPA_A_*`). On a plate or a string, whose point compliance
/// converges (a plate's residual above k falls as 1/(4 pi D k^2)), the
/// patch alone would ask far more than matters for a patch tiny against
/// the boundary (an SI bead's Hertz radius on a 0.3 m plate: 2e7 modes):
/// there the counts are those that leave out modes faster than the
/// contacts (`LEFT_OUT_OMEGA_TC`) holding at most the preset's share of
/// the contact's compliance (`RESIDUAL_*`), and the disk's rule only
/// bounds them.
fn preset_modes(
    accuracy: Accuracy,
    b: &dyn Modal,
    kind: BoundaryKind,
    load: Load,
    patch: f64,
    contact: &ContactScales,
) -> Result<ModeSelection, SceneError> {
    let size = b.lengths();
    let ka = match accuracy {
        Accuracy::Fast => KAPPA_A_FAST,
        Accuracy::Balanced => KAPPA_A_BALANCED,
        Accuracy::Reference => KAPPA_A_REFERENCE,
    };
    // |kappa| of the corner mode (m_max, n_max) is kappa_max: each direction
    // gets kappa_max / sqrt(dims). Counted in floating point first: a tiny
    // patch or a huge boundary asks for more modes than any index can hold.
    let by_patch = if load == Load::Disk {
        ka / patch / (size.len() as f64).sqrt()
    } else {
        f64::INFINITY
    };
    let allowed = crate::solver::residual_allowed(accuracy);
    let per_dim = if kind == BoundaryKind::Membrane {
        by_patch
    } else {
        by_patch.min(quasi_static_from(b, load, patch, contact, allowed))
    };
    let counts: Vec<f64> = size
        .iter()
        .map(|l| (per_dim * l / std::f64::consts::PI).ceil().max(1.0))
        .collect();
    let total: f64 = counts.iter().product();
    if total.is_nan() || total > MAX_MODES as f64 {
        let why = if per_dim == by_patch {
            "for this patch radius and size".to_string()
        } else {
            format!("for the modes it leaves out to hold at most {allowed:e} of the boundary contact's compliance")
        };
        return Err(SceneError::new(
            "boundary.modes",
            format!(
                "the {} preset would need {total:.3e} modes {why} (at most {MAX_MODES}): give boundary.modes or omega_max",
                accuracy.name()
            ),
        )
        .with_allowed(format!("at most {MAX_MODES} modes")));
    }
    Ok(ModeSelection::Counts(
        counts.iter().map(|&c| c as usize).collect(),
    ))
}

/// The least wavenumber above which every mode is faster than
/// `LEFT_OUT_OMEGA_TC` / Tc and the modes hold at most `allowed` of the
/// contact's compliance; infinite if none is found within 1e12 times the
/// first mode's (no run could keep the modes below it). Both conditions
/// only loosen as the wavenumber grows: bracketed by factors of 16, then
/// bisected in ln k to 1e-3 (the share needs no more: its factor is known
/// to within 10x).
fn quasi_static_from(
    b: &dyn Modal,
    load: Load,
    patch: f64,
    contact: &ContactScales,
    allowed: f64,
) -> f64 {
    let w_min = LEFT_OUT_OMEGA_TC / contact.time;
    let target = allowed * contact.compliance;
    let ok = |k: f64| {
        b.omega2(k * k) >= w_min * w_min
            && boundary::residual_compliance(b, load, patch, k) <= target
    };
    let first = b
        .lengths()
        .iter()
        .map(|l| std::f64::consts::PI / l)
        .fold(f64::INFINITY, f64::min);
    if ok(first) {
        return first;
    }
    let mut hi = first;
    while !ok(hi) {
        hi *= 16.0;
        if hi >= 1e12 * first {
            return f64::INFINITY;
        }
    }
    let mut lo = hi / 16.0;
    while hi / lo > 1.001 {
        let mid = (lo * hi).sqrt();
        if ok(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    hi
}

/// The rectangle of mode numbers that omega_max spans, bounded like counts
/// before a single mode is enumerated.
fn omega_max_modes(b: &dyn Modal, omega_max: f64) -> Result<ModeSelection, SceneError> {
    let maxes = boundary::omega_max_counts(b, omega_max);
    let total: f64 = maxes.iter().product();
    // the modes below omega_max fill about pi/4 of the rectangle (a quarter
    // ellipse); refuse what would enumerate more than the count limit
    let expected = total * std::f64::consts::FRAC_PI_4.powi(maxes.len() as i32 - 1);
    if expected.is_nan() || expected > MAX_MODES as f64 {
        return Err(SceneError::new(
            "boundary.omega_max",
            format!("asks for about {total:.3e} modes (at most {MAX_MODES}): lower it, or give boundary.modes"),
        )
        .with_allowed(format!("at most {MAX_MODES} modes")));
    }
    Ok(ModeSelection::OmegaMax(omega_max))
}

/// A boundary so stiff or light that its frequencies overflow is refused by
/// the key that made it so.
fn check_frequencies(
    b: &dyn Modal,
    size: &[f64],
    stiffness_key: &str,
    time: f64,
    units: Units,
) -> Result<(), SceneError> {
    let base: f64 = size
        .iter()
        .map(|l| (std::f64::consts::PI / l).powi(2))
        .sum();
    let ok = |w2: f64| w2.is_finite() && (0.0..1e200).contains(&w2);
    let w2 = b.omega2(base);
    if ok(w2) && w2 > 0.0 {
        return Ok(());
    }
    let key = if !ok(b.omega2(0.0)) {
        "boundary.foundation"
    } else {
        stiffness_key
    };
    Err(SceneError::new(
        key,
        format!(
            "makes the boundary's frequencies overflow (omega^2 = {} for its first mode): its ratio to boundary.density is too large",
            shown(w2, 1.0 / (time * time), "1/s^2", units)
        ),
    ))
}

/// Scaled speed of chain i: its impact velocity, or what its other
/// excitations give (`chain_speed`).
fn speed_of(raw: &[ChainParams], chains: &[ChainModel], vu: f64, i: usize) -> f64 {
    chains[i].velocity.max(chain_speed(&raw[i]) / vu)
}

/// Peak overlap of chain i's last granule striking a rigid flat at the
/// chain's speed (scaled).
fn boundary_peak(
    raw: &[ChainParams],
    scaled: &[ChainParams],
    chains: &[ChainModel],
    vu: f64,
    i: usize,
) -> f64 {
    let c = &scaled[i];
    peak_overlap(
        *c.masses.last().unwrap(),
        speed_of(raw, chains, vu, i),
        c.k_b,
    )
}

/// Hertz contact radius sqrt(R_N d_max) of the last granule of the most
/// strongly excited chain striking a flat at its impact speed.
fn default_patch_radius(
    raw: &[ChainParams],
    scaled: &[ChainParams],
    chains: &[ChainModel],
    lu: f64,
    vu: f64,
) -> Result<f64, SceneError> {
    let speed = |i: usize| speed_of(raw, chains, vu, i);
    let i = (0..chains.len())
        .max_by(|&a, &b| speed(a).total_cmp(&speed(b)))
        .expect("at least one chain");
    let r = raw[i].radius_last.ok_or_else(|| {
        SceneError::new(
            "boundary.patch_radius",
            "is required for a disk load unless the granules are given by their material (radius)",
        )
    })? / lu;
    Ok((r * boundary_peak(raw, scaled, chains, vu, i)).sqrt())
}

/// The compliance a boundary contact's approach sees (scaled): the Hertz
/// secant compliance 1/(k_b d_max^(1/2)) of the stiffest chain's last
/// granule on a rigid flat, plus what the unbounded medium yields to a
/// force over the fastest contact, Tc Y (Y its point mobility; none on a
/// membrane). A static compliance R missing from the boundary changes the
/// approach by R F against this times F. Infinite when no chain presses
/// on the boundary.
fn boundary_contact_compliance(
    raw: &[ChainParams],
    scaled: &[ChainParams],
    chains: &[ChainModel],
    vu: f64,
    mobility: Option<f64>,
    t_contact: f64,
) -> f64 {
    let hertz = (0..chains.len())
        .filter(|&i| scaled[i].k_b > 0.0)
        .map(|i| 1.0 / (scaled[i].k_b * boundary_peak(raw, scaled, chains, vu, i).sqrt()))
        .filter(|c| c.is_finite())
        .fold(f64::INFINITY, f64::min);
    let yielded = mobility.map_or(0.0, |y| y * t_contact);
    if hertz.is_finite() {
        hertz + yielded
    } else if yielded > 0.0 && yielded.is_finite() {
        yielded
    } else {
        f64::INFINITY
    }
}

/// Every load patch inside the boundary (`medium::inside`: the rule the
/// scene and the kernels take too), named by the coordinate that leaves it.
fn check_patch_inside(
    contacts: &[Vec<f64>],
    size: &[f64],
    a: f64,
    lu: f64,
    units: Units,
) -> Result<(), SceneError> {
    match medium::first_outside(contacts, size, a) {
        None => Ok(()),
        Some((i, d)) => Err(SceneError::new(
            format!("chains.{i}.at.{d}"),
            format!(
                "the load patch (radius {}) does not lie inside the boundary",
                shown(a, lu, "m", units)
            ),
        )),
    }
}

/// The exact kernel's disks apart from each other, refused by the later
/// chain's contact point.
fn check_patches_apart(g: &Geometry, lu: f64, units: Units) -> Result<(), SceneError> {
    match medium::first_overlap(&g.contacts, g.patch_radius) {
        None => Ok(()),
        Some((j, i, d)) => Err(SceneError::new(
            format!("chains.{i}.at"),
            format!(
                "its load patch (radius {}) overlaps that of chains.{j} (centres {} apart): the exact response kernel takes load patches that do not overlap; move the contact, or sum the kernel from modes (boundary.kernel = \"modes\") or use representation = \"modes\"",
                shown(g.patch_radius, lu, "m", units),
                shown(d, lu, "m", units),
            ),
        )),
    }
}
