//! The FMUs of the shared library: each kind names its model and its variable table. The same
//! binary is shipped under every model identifier; `fmi2Instantiate` picks the kind from the
//! GUID (this is the only place that maps a kind to a model).

use crate::model::Model;
use crate::models::{controller, vehicle};
use crate::variables::Table;

/// Which FMU.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FmuKind {
    Controller,
    Vehicle,
}

impl FmuKind {
    pub const ALL: [FmuKind; 2] = [FmuKind::Controller, FmuKind::Vehicle];

    pub fn table(self) -> &'static Table {
        match self {
            FmuKind::Controller => controller::table(),
            FmuKind::Vehicle => vehicle::table(),
        }
    }
    /// A new, unbuilt model of this kind.
    pub fn new_model(self) -> Box<dyn Model> {
        match self {
            FmuKind::Controller => Box::new(controller::ControllerModel::default()),
            FmuKind::Vehicle => Box::new(vehicle::VehicleFmu::default()),
        }
    }
    /// The model identifier (file name of the binary, `binaries/linux64/<id>.so`).
    pub fn model_identifier(self) -> &'static str {
        self.table().model_identifier
    }
    /// The GUID: a hash of the table (and the crate version), formatted as a UUID.
    pub fn guid(self) -> &'static str {
        &self.table().guid
    }
    /// The kind whose GUID this is.
    pub fn from_guid(guid: &str) -> Option<FmuKind> {
        FmuKind::ALL.into_iter().find(|k| k.guid() == guid)
    }
    /// Code in a serialised FMU state.
    pub fn code(self) -> u8 {
        self as u8
    }
    pub fn from_code(c: u8) -> Option<FmuKind> {
        FmuKind::ALL.into_iter().find(|k| k.code() == c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn guids_are_distinct_and_identify_the_kind() {
        let (a, b) = (FmuKind::Controller.guid(), FmuKind::Vehicle.guid());
        assert_ne!(a, b);
        assert_eq!(FmuKind::from_guid(a), Some(FmuKind::Controller));
        assert_eq!(FmuKind::from_guid(b), Some(FmuKind::Vehicle));
        assert_eq!(FmuKind::from_guid("{nope}"), None);
        for k in FmuKind::ALL {
            assert_eq!(FmuKind::from_code(k.code()), Some(k));
            assert!(std::ptr::eq(k.new_model().table(), k.table()));
        }
        assert_eq!(FmuKind::Controller.model_identifier(), "ecam_controller");
        assert_eq!(FmuKind::Vehicle.model_identifier(), "ecam_vehicle");
    }
}
