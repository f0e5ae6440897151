//! `Unhinted(&model)`: the model's values and derivatives, without any of its
//! structural hints (`jacobian_pattern`, `hessian_pattern`, `at_rest` keep
//! their defaults: dense patterns, never at rest), so that a test can compare
//! the shortcuts taken from the hints against the plain computation
//! (`#[path = "common/unhinted.rs"] mod unhinted;`).

// Each test crate uses only some of these.
#![allow(dead_code)]

use beam_handling::model::{BeamPlant, Dynamics, ModelError};
use nalgebra::DMatrix;

/// `M` with the default (dense, never at rest) structural hints.
pub struct Unhinted<'a, M>(pub &'a M);

impl<M: Dynamics> Dynamics for Unhinted<'_, M> {
    type Workspace = M::Workspace;
    fn nx(&self) -> usize {
        self.0.nx()
    }
    fn nu(&self) -> usize {
        self.0.nu()
    }
    fn dof(&self) -> usize {
        self.0.dof()
    }
    fn new_workspace(&self) -> M::Workspace {
        self.0.new_workspace()
    }
    fn eval(&self, ws: &mut M::Workspace, x: &[f64], u: &[f64], xdot: &mut [f64]) {
        self.0.eval(ws, x, u, xdot)
    }
    fn eval_with_jacobians(
        &self,
        ws: &mut M::Workspace,
        x: &[f64],
        u: &[f64],
        xdot: &mut [f64],
        dfdx: &mut DMatrix<f64>,
        dfdu: &mut DMatrix<f64>,
    ) {
        self.0.eval_with_jacobians(ws, x, u, xdot, dfdx, dfdu)
    }
    fn hessian_contraction(
        &self,
        ws: &mut M::Workspace,
        x: &[f64],
        u: &[f64],
        weights: &[f64],
        out: &mut DMatrix<f64>,
    ) -> bool {
        self.0.hessian_contraction(ws, x, u, weights, out)
    }
}

impl<M: BeamPlant> BeamPlant for Unhinted<'_, M> {
    fn theta_index(&self) -> usize {
        self.0.theta_index()
    }
    fn equilibrium_at(&self, q: &[f64]) -> Result<f64, ModelError> {
        self.0.equilibrium_at(q)
    }
}
