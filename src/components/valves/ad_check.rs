//! Test support for the [`ValveDynamics`] members: the Jacobian of `rhs` and `flows` from
//! dual numbers against central finite differences of their f64 evaluation.

use super::{Ports, ValveDynamics};
use crate::ad::{Dual, Real};

/// Scale of the four port pressures \[Pa\], for their difference steps and the error norm.
const PORT_SCALE_PA: f64 = 1e6;
/// Difference step relative to each input's scale \[1\].
const REL_STEP: f64 = 1e-6;

/// The outputs dx/dt, q_A, q_B, q_P at `inputs` = the M states, u, p_S, p_T, p_A, p_B.
fn outputs<T: Real, V: ValveDynamics<M>, const M: usize>(valve: &V, inputs: &[T]) -> Vec<T> {
    let x: [T; M] = std::array::from_fn(|k| inputs[k]);
    let ports = Ports {
        p_s: inputs[M + 1],
        p_t: inputs[M + 2],
        p_a: inputs[M + 3],
        p_b: inputs[M + 4],
    };
    let mut dx = [T::cst(0.0); M];
    valve.rhs(inputs[M], &ports, &x, &mut dx);
    let q = valve.flows(&x, &ports);
    dx.into_iter().chain([q.q_a, q.q_b, q.q_p]).collect()
}

/// Evaluates `valve` on `Dual<K>` (K = M + 5) seeded on every state (magnitudes `x_scale`), on
/// u and on each port, asserts that the values equal the f64 evaluation to the bit and that
/// each partial ∂f_i/∂z_j is within `tol` of its central difference, the error taken as
/// |AD − FD|·s_j / max_j(|∂f_i/∂z_j|·s_j) with s_j the scale of input j (so rows of mixed
/// units compare alike); prints the largest such error.
pub fn check_jacobian<V: ValveDynamics<M>, const M: usize, const K: usize>(
    valve: &V,
    label: &str,
    u: f64,
    ports: Ports,
    x: [f64; M],
    x_scale: [f64; M],
    tol: f64,
) {
    assert_eq!(K, M + 5, "one lane per state, for u and for each port");
    let point: Vec<f64> = x
        .into_iter()
        .chain([u, ports.p_s, ports.p_t, ports.p_a, ports.p_b])
        .collect();
    let scale: Vec<f64> = x_scale
        .into_iter()
        .chain([1.0])
        .chain([PORT_SCALE_PA; 4])
        .collect();
    let seeded: Vec<Dual<K>> = point
        .iter()
        .enumerate()
        .map(|(lane, &z)| Dual::seed(z, lane))
        .collect();
    let ad = outputs(valve, &seeded);
    let plain = outputs(valve, &point);
    for (i, (d, f)) in ad.iter().zip(&plain).enumerate() {
        assert_eq!(d.re.to_bits(), f.to_bits(), "{label}: output {i} value");
    }
    // fd[j][i] = ∂f_i/∂z_j by central differences over the step actually taken.
    let fd: Vec<Vec<f64>> = (0..K)
        .map(|j| {
            let (mut up, mut down) = (point.clone(), point.clone());
            up[j] += REL_STEP * scale[j];
            down[j] -= REL_STEP * scale[j];
            let width = up[j] - down[j];
            let (f_up, f_down) = (outputs(valve, &up), outputs(valve, &down));
            f_up.iter()
                .zip(f_down)
                .map(|(a, b)| (a - b) / width)
                .collect()
        })
        .collect();
    let mut worst: f64 = 0.0;
    for (i, d) in ad.iter().enumerate() {
        assert!(d.is_finite(), "{label}: output {i} {d:?}");
        let norm = (0..K)
            .map(|j| d.eps[j].abs().max(fd[j][i].abs()) * scale[j])
            .fold(0.0, f64::max);
        if norm == 0.0 {
            continue; // a constant output (a spool held on its stop)
        }
        for j in 0..K {
            let err = (d.eps[j] - fd[j][i]).abs() * scale[j] / norm;
            assert!(
                err <= tol,
                "{label}: ∂out{i}/∂in{j} AD {} vs FD {} (error {err:.2e})",
                d.eps[j],
                fd[j][i]
            );
            worst = worst.max(err);
        }
    }
    eprintln!("{label}: largest scaled error {worst:.2e}");
}
