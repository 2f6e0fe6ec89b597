//! One compiled spec for the held jobs whose specs are the same. A burst of one preset (a
//! class posting the same exercise, a study run again, a load test) is validated job by
//! job, as every submission is, but the jobs hold one [`Spec`]: the fault effectiveness
//! tables that the first run of a spec builds ([`crate::sim::actuator::KappaTables`]) are
//! then built once for all of them, and a queue of such jobs holds one compiled spec
//! instead of one each.
//!
//! Two specs are the same when their resolved inputs serialise to the same JSON: the text
//! the store keeps, from which a restart compiles the job again, so the compiled spec is a
//! function of it (under the server's one set of limits). The map holds no spec: only weak
//! references, which die with the last job that holds their spec.

use std::collections::HashMap;
use std::sync::{Arc, Mutex, Weak};

use crate::sim::Spec;

/// Past this many entries, the map drops those whose spec no job holds any more.
const PRUNE_AT: usize = 64;

#[derive(Default)]
pub(super) struct SharedSpecs {
    specs: Mutex<HashMap<String, Weak<Spec>>>,
}

impl SharedSpecs {
    /// The compiled spec to hold for `spec`, just checked: one that a held job has for the
    /// same input, or `spec` itself, which later jobs of the same input will share.
    pub fn share(&self, spec: Spec) -> Arc<Spec> {
        let key = super::store::column::text(&spec.input);
        let mut specs = self.specs.lock().expect("shared specs lock");
        if let Some(held) = specs.get(&key).and_then(Weak::upgrade) {
            return held;
        }
        if specs.len() >= PRUNE_AT {
            specs.retain(|_, held| held.strong_count() > 0);
        }
        let spec = Arc::new(spec);
        specs.insert(key, Arc::downgrade(&spec));
        spec
    }

    /// The entries in the map, live or not (for tests).
    #[cfg(test)]
    fn len(&self) -> usize {
        self.specs.lock().expect("shared specs lock").len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn checked(seed: u64) -> Spec {
        let mut document = crate::sim::presets::preset("example1").expect("the preset");
        document["noise"]["seed"] = serde_json::json!(seed);
        let input = crate::sim::parse_document(&document).expect("the preset parses");
        crate::sim::validate(input, &crate::sim::Limits::default()).expect("it validates")
    }

    #[test]
    fn jobs_of_one_input_hold_one_spec_and_its_tables() {
        let shared = SharedSpecs::default();
        let first = shared.share(checked(7));
        let second = shared.share(checked(7));
        assert!(Arc::ptr_eq(&first, &second));
        let other = shared.share(checked(8));
        assert!(!Arc::ptr_eq(&first, &other));
        assert_eq!(other.seed, 8);
        assert_eq!(first.seed, 7);
        // The tables a run builds on the one spec are there for the other job.
        let fault = first.actuator.fault.as_ref().expect("example1 has a fault");
        assert!(fault.tables.grid().is_some(), "example1 tabulates kappa");
        crate::sim::simulate(&first, &mut crate::sim::Recorder::default());
        let fault = second.actuator.fault.as_ref().expect("the same fault");
        assert!(fault.tables.is_built());
    }

    #[test]
    fn a_spec_no_job_holds_is_not_kept() {
        let shared = SharedSpecs::default();
        let first = shared.share(checked(1));
        let weak = Arc::downgrade(&first);
        drop(first);
        assert!(weak.upgrade().is_none(), "the map holds no spec");
        // Compiled anew, not revived.
        let again = shared.share(checked(1));
        assert_eq!(Arc::strong_count(&again), 1);
        for seed in 0..(PRUNE_AT as u64 + 10) {
            drop(shared.share(checked(100 + seed)));
        }
        assert!(shared.len() <= PRUNE_AT + 1, "dead entries are dropped");
    }
}
