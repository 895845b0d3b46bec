//! The per-contact chain loops the fused passes (`scheme::granules`)
//! replaced, one Verlet stage at a time: kept as they were, so that the
//! bit-identity test and the chain benchmark compare against the same code.
#![allow(dead_code)]

use granrs::contact::{hertz_force, hertz_potential};
use granrs::model::Model;
use granrs::State;

pub fn kick_drift(s: &mut State, h: f64) {
    let hh = 0.5 * h;
    for ((u, v), a) in s.u.iter_mut().zip(s.v.iter_mut()).zip(&s.a) {
        *v += hh * a;
        *u += h * *v;
    }
}

pub fn inter_granule_forces(model: &Model, s: &mut State) {
    for (c, ch) in model.chains.iter().enumerate() {
        let last = ch.last();
        let mut pe = 0.0;
        for g in ch.offset..last {
            let d = s.u[g] - s.u[g + 1] - model.gap[g];
            let f = hertz_force(model.k[g], d);
            s.d[g] = d;
            s.f[g] = f;
            pe += hertz_potential(f, d);
        }
        s.potential[c] = pe;
    }
}

pub fn rigid_boundary_forces(model: &Model, s: &mut State) {
    for (c, ch) in model.chains.iter().enumerate() {
        let last = ch.last();
        let d = s.u[last] - model.gap[last];
        let f = hertz_force(model.k[last], d);
        s.d[last] = d;
        s.f[last] = f;
        s.interface[c] = hertz_potential(f, d);
    }
}

pub fn accelerations(model: &Model, s: &mut State) {
    for ch in &model.chains {
        let mut left = 0.0;
        for g in ch.range() {
            let f = s.f[g];
            s.a[g] = (left - f) * model.inv_mass[g];
            left = f;
        }
    }
}

pub fn kick_kinetic(model: &Model, s: &mut State, h: f64) {
    let hh = 0.5 * h;
    for (c, ch) in model.chains.iter().enumerate() {
        let mut ke = 0.0;
        for g in ch.range() {
            let v = s.v[g] + hh * s.a[g];
            s.v[g] = v;
            ke += model.mass[g] * v * v;
        }
        s.kinetic[c] = 0.5 * ke;
    }
}

pub fn init(model: &Model, s: &mut State) {
    inter_granule_forces(model, s);
    rigid_boundary_forces(model, s);
    accelerations(model, s);
    kick_kinetic(model, s, 0.0);
}

pub fn step(model: &Model, s: &mut State, fractions: &[f64], h: f64, n: u64) {
    for &w in fractions {
        let tau = w * h;
        kick_drift(s, tau);
        inter_granule_forces(model, s);
        rigid_boundary_forces(model, s);
        accelerations(model, s);
        kick_kinetic(model, s, tau);
    }
    s.t = n as f64 * h;
}
