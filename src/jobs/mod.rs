//! Jobs: the worker pool, job lifecycle, ensembles and storage.

pub mod ensemble;
