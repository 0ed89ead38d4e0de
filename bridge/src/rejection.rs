//! Why a sample was refused: what the signature check (`auth`) and the freshness check
//! (`fresh`) both answer, counted by kind.

use crate::envelope::DecodeError;

/// Why a sample was refused. [`Rejection::kind`] names the class for counting.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Rejection {
    #[error("{0}")]
    Decode(DecodeError),
    #[error("unsigned")]
    Unsigned,
    #[error("signed by another key (key id {0})")]
    WrongKey(String),
    #[error("bad signature")]
    BadSignature,
    #[error("vehicle id {0:?} under the key of another vehicle")]
    WrongVehicle(String),
    #[error("replayed or out of order: {0}")]
    Replayed(String),
    #[error("not proven live: {0}")]
    Unproven(String),
}

impl Rejection {
    pub fn kind(&self) -> &'static str {
        match self {
            Rejection::Decode(_) => "undecodable",
            Rejection::Unsigned => "unsigned",
            Rejection::WrongKey(_) => "wrong key",
            Rejection::BadSignature => "bad signature",
            Rejection::WrongVehicle(_) => "wrong vehicle",
            Rejection::Replayed(_) => "replayed",
            Rejection::Unproven(_) => "unproven",
        }
    }
}
