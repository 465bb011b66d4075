//! Shared helpers of the Rust integration tests: run the model through the generic FMI
//! instance (the same code the C ABI calls), by variable name.

#![allow(dead_code)]

use servo_cylinder::fmi2::instance::Instance;
use servo_cylinder::fmi2::{Interface, Model, Status};
use servo_cylinder::ExportedModel as M;

pub fn vr(name: &str) -> u32 {
    M::variables()
        .iter()
        .find(|v| v.name == name)
        .unwrap_or_else(|| panic!("no variable {name}"))
        .vr
}

/// A fresh instance of the full FMU (its own GUID, no logger) for `interface`.
pub fn instantiate(interface: Interface) -> Instance<M> {
    Instance::<M>::new(
        interface,
        M::INSTANTIATION_TOKEN.as_str(),
        None,
        None,
        false,
    )
    .map_err(|e| e.1)
    .expect("instantiate")
}

pub struct Sim {
    pub inst: Instance<M>,
    pub t: f64,
}

impl Sim {
    /// Instantiated, set up with `tol`, parameters/start values applied, initialized.
    pub fn new(values: &[(&str, f64)], tol: f64) -> Sim {
        Sim::with_modes(&[], values, tol)
    }

    /// As [`Sim::new`], with enumeration parameters set by item number first.
    pub fn with_modes(enums: &[(&str, i32)], values: &[(&str, f64)], tol: f64) -> Sim {
        let mut inst = instantiate(Interface::CoSimulation);
        assert_eq!(inst.setup_experiment(Some(tol), 0.0, None), Status::Ok);
        assert_eq!(inst.enter_initialization_mode(), Status::Ok);
        for (n, v) in enums {
            let e = M::enum_variables()
                .iter()
                .find(|e| e.name == *n)
                .expect("enumeration");
            assert_eq!(
                inst.set_integer(&[e.vr], &[*v]),
                Status::Ok,
                "setting {n} = {v}"
            );
        }
        for (n, v) in values {
            assert_eq!(
                inst.set_real(&[vr(n)], &[*v]),
                Status::Ok,
                "setting {n} = {v}"
            );
        }
        assert_eq!(inst.exit_initialization_mode(), Status::Ok);
        Sim { inst, t: 0.0 }
    }

    pub fn get(&mut self, name: &str) -> f64 {
        let mut v = [0.0];
        assert_eq!(self.inst.get_real(&[vr(name)], &mut v), Status::Ok);
        v[0]
    }

    pub fn stats(&self) -> servo_cylinder::solver::Stats {
        self.inst.model().expect("initialized").stats()
    }

    pub fn set(&mut self, name: &str, value: f64) {
        assert_eq!(self.inst.set_real(&[vr(name)], &[value]), Status::Ok);
    }

    /// Steps of `h` until `t_end`, calling `each` after every step.
    pub fn run(&mut self, t_end: f64, h: f64, mut each: impl FnMut(&mut Sim)) {
        let n = ((t_end - self.t) / h).round() as usize;
        let t0 = self.t;
        for k in 0..n {
            let t = t0 + k as f64 * h;
            assert_eq!(self.inst.do_step(t, h), Status::Ok, "step at {t}");
            self.t = t + h;
            each(self);
        }
    }
}
