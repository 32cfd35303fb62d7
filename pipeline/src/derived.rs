//! What the stages derive from the database and their parameters before the first scan — the
//! belief's class models, the registrar's templates, the planner's class views with their
//! self-occlusion tables — built in memory here; the `cache` crate keeps them on disk.

use std::sync::Arc;
use std::time::Instant;

use belief::{class_models, ClassModel};
use planner::visibility::ClassView;
use planner::Planner;
use rayon::prelude::*;
use registrar::template::Template;
use world::Database;

use crate::StageParams;

/// Which derived parts a process needs: each stage only its own.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Parts {
    pub models: bool,
    pub templates: bool,
    pub views: bool,
}

impl Parts {
    pub const ALL: Parts = Parts {
        models: true,
        templates: true,
        views: true,
    };
    pub const NONE: Parts = Parts {
        models: false,
        templates: false,
        views: false,
    };
    pub const REGISTRAR: Parts = Parts {
        templates: true,
        ..Parts::NONE
    };
    pub const BELIEF: Parts = Parts {
        models: true,
        ..Parts::NONE
    };
    pub const PLANNER: Parts = Parts {
        models: true,
        views: true,
        ..Parts::NONE
    };
}

/// The derived parts asked for; a part not asked for is empty.
#[derive(Default)]
pub struct Derived {
    /// One per database class, in its order.
    pub models: Vec<ClassModel>,
    pub templates: Vec<Template>,
    /// Shared by every planner over the models (one per policy in `vantage eval`).
    pub views: Arc<[ClassView]>,
}

impl Derived {
    /// Builds the parts asked for, in memory for this process: the views' self-occlusion
    /// tables fill as the planner asks (as before there was a cache).
    pub fn build(db: &Database, params: &StageParams, parts: Parts) -> Self {
        Self::build_reporting(db, params, parts, false, &mut |_, _| {})
    }

    /// Every part, to be kept: the views filled (every self-occlusion bin cast), so that a
    /// planner over them never casts — the same decisions as filling on demand, since a cast
    /// depends only on its bin and sample. `done` hears each part's name and build time (ms).
    pub fn build_to_keep(
        db: &Database,
        params: &StageParams,
        done: &mut dyn FnMut(&'static str, f64),
    ) -> Self {
        Self::build_reporting(db, params, Parts::ALL, true, done)
    }

    fn build_reporting(
        db: &Database,
        params: &StageParams,
        parts: Parts,
        fill_views: bool,
        done: &mut dyn FnMut(&'static str, f64),
    ) -> Self {
        let mut timed = |name: &'static str, wanted: bool, build: &mut dyn FnMut()| {
            if wanted {
                let t = Instant::now();
                build();
                done(name, t.elapsed().as_secs_f64() * 1e3);
            }
        };
        let mut templates = Vec::new();
        timed("templates", parts.templates, &mut || {
            templates = (0..db.objects.len())
                .into_par_iter()
                .map(|i| Template::build(db, i, &params.registrar))
                .collect();
        });
        let mut models = Vec::new();
        timed("models", parts.models || parts.views, &mut || {
            models = class_models(db);
        });
        let mut views: Arc<[ClassView]> = Arc::new([]);
        timed("views", parts.views, &mut || {
            views = if fill_views {
                Planner::filled_views(&models, &params.planner, &params.belief).into()
            } else {
                Planner::views_of(&models, &params.planner).into()
            };
        });
        // The models were built for the views too.
        Self {
            models,
            templates,
            views,
        }
        .keep(parts)
    }

    /// Only the `parts` of these (the rest dropped).
    pub fn keep(self, parts: Parts) -> Self {
        Self {
            models: if parts.models {
                self.models
            } else {
                Vec::new()
            },
            templates: if parts.templates {
                self.templates
            } else {
                Vec::new()
            },
            views: if parts.views {
                self.views
            } else {
                Arc::new([])
            },
        }
    }
}
