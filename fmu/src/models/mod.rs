//! The models behind the generic FMI instance: the controller and the vehicle, each with its
//! variable table, and the parameter machinery they share.

pub mod controller;
pub mod params;
pub mod vehicle;
