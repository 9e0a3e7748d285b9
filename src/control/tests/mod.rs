//! Tests of the control core. `design_model` is the RK4 simulator of (6)/(9) they share.

mod adaptation;
mod derivatives;
mod design_model;
mod lyapunov;
mod reference;
mod safety;
