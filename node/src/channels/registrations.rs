//! `registrations`: every class's fit to the target, one record per class (several for a
//! class with no revolve axis).

use registrar::ClassFit;
use wire::messages::{Registration, RegistrationsHeader, Stamp, WirePose2};

use super::{Channel, Input, Output};

pub struct RegistrationsChannel;

impl Channel for RegistrationsChannel {
    const ID: Option<wire::ChannelId> = Some(wire::ChannelId::Registrations);
    type Payload = Registration;
    type Header = RegistrationsHeader;
}

impl Input for RegistrationsChannel {
    type Plain<'a> = Vec<ClassFit>;

    fn decode(_: &RegistrationsHeader, payload: &[Registration]) -> Vec<ClassFit> {
        payload
            .iter()
            .map(|r| ClassFit {
                class_index: r.class_index as usize,
                pose: r.pose.into(),
                fitness: registrar::Fitness {
                    error: r.fitness,
                    correspondences: r.correspondences as usize,
                    symmetry_labels: r.symmetry_labels,
                },
            })
            .collect()
    }

    fn into_owned(fits: Vec<ClassFit>) -> Vec<ClassFit> {
        fits
    }
}

impl Output for RegistrationsChannel {
    type Plain<'a> = Vec<ClassFit>;

    fn header(_: &Vec<ClassFit>, stamp: Stamp) -> RegistrationsHeader {
        RegistrationsHeader { stamp }
    }

    fn len(fits: &Vec<ClassFit>) -> usize {
        fits.len()
    }

    fn element(fits: &Vec<ClassFit>, i: usize) -> Registration {
        let f = &fits[i];
        Registration {
            class_index: f.class_index as u32,
            pose: WirePose2::from(f.pose),
            fitness: f.fitness.error,
            correspondences: f.fitness.correspondences as u32,
            symmetry_labels: f.fitness.symmetry_labels,
        }
    }
}
