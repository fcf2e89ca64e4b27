//! Writing distance volumes and meshes for other tools.

pub mod nrrd;
