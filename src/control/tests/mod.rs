//! Tests of the control core. `design_model` is the RK4 simulator of (6)/(9) they share.

mod adaptation;
mod command_filter;
mod derivatives;
mod design_model;
mod heave_bias;
mod lyapunov;
mod reference;
mod safety;
