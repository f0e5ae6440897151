//! The classical RK4 tableau and one substep, shared by the plain step, the
//! sensitivities, the second-order adjoint and the ODE step of the replay.

/// Nodes c_i (also the only non-zero a_{i,i−1} of the tableau).
pub const NODES: [f64; 4] = [0.0, 0.5, 0.5, 1.0];
/// Weights 6 b_i (the substep multiplies Σ by δ/6).
pub const WEIGHTS: [f64; 4] = [1.0, 2.0, 2.0, 1.0];

/// X_i = x_s + c k_{i−1} (c = c_i δ); stage 0 copies (k may hold a stale
/// non-finite value).
#[inline(always)]
pub(super) fn stage_state(xs: &mut [f64], x: &[f64], k: &[f64], stage: usize, c: f64) {
    if stage == 0 {
        xs.copy_from_slice(x);
    } else {
        for (o, (x, k)) in xs.iter_mut().zip(x.iter().zip(k)) {
            *o = x + c * k;
        }
    }
}

/// One substep of length δ (s): k_i = f(X_i) by `stage(i, X_i, k_i)`, then
/// x ← x + δ/6 Σ 6b_i k_i. `xs`, `k` and `acc` are scratch of x's length.
#[inline(always)]
pub(super) fn substep(
    delta: f64,
    x: &mut [f64],
    xs: &mut [f64],
    k: &mut [f64],
    acc: &mut [f64],
    mut stage: impl FnMut(usize, &[f64], &mut [f64]),
) {
    for i in 0..4 {
        stage_state(xs, x, k, i, NODES[i] * delta);
        stage(i, xs, k);
        if i == 0 {
            acc.copy_from_slice(k);
        } else {
            let b = WEIGHTS[i];
            acc.iter_mut().zip(k.iter()).for_each(|(a, k)| *a += b * k);
        }
    }
    let f = delta / 6.0;
    x.iter_mut().zip(acc.iter()).for_each(|(x, a)| *x += f * a);
}
