//! Where a job stands in its lifecycle (SPEC 5.2): waiting, running, or how it ended. How
//! a run itself ended is [`sim::Status`]; the job adds the states around the run.

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use crate::sim;

/// How a job stands or ended (SPEC 5.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum JobStatus {
    Queued,
    Running,
    /// Ran to t_end.
    Completed,
    /// |z_i| reached kb_i; the law is undefined there.
    BarrierCrossed,
    /// A value became non-finite.
    Diverged,
    /// |x_i| reached kc_i with `sim.on_state_violation = "stop"`.
    StateViolation,
    Cancelled,
    /// An internal error, with a message.
    Failed,
    /// The server stopped mid-run.
    Interrupted,
}

impl JobStatus {
    pub fn as_str(self) -> &'static str {
        match self {
            JobStatus::Queued => "queued",
            JobStatus::Running => "running",
            JobStatus::Completed => "completed",
            JobStatus::BarrierCrossed => "barrier_crossed",
            JobStatus::Diverged => "diverged",
            JobStatus::StateViolation => "state_violation",
            JobStatus::Cancelled => "cancelled",
            JobStatus::Failed => "failed",
            JobStatus::Interrupted => "interrupted",
        }
    }

    pub fn parse(text: &str) -> Option<JobStatus> {
        Some(match text {
            "queued" => JobStatus::Queued,
            "running" => JobStatus::Running,
            "completed" => JobStatus::Completed,
            "barrier_crossed" => JobStatus::BarrierCrossed,
            "diverged" => JobStatus::Diverged,
            "state_violation" => JobStatus::StateViolation,
            "cancelled" => JobStatus::Cancelled,
            "failed" => JobStatus::Failed,
            "interrupted" => JobStatus::Interrupted,
            _ => return None,
        })
    }

    /// True once the job will not change any more.
    pub fn is_final(self) -> bool {
        !matches!(
            self,
            JobStatus::Queued | JobStatus::Running | JobStatus::Interrupted
        )
    }
}

/// A job whose run ended stands as the run ended.
impl From<sim::Status> for JobStatus {
    fn from(status: sim::Status) -> JobStatus {
        match status {
            sim::Status::Completed => JobStatus::Completed,
            sim::Status::BarrierCrossed => JobStatus::BarrierCrossed,
            sim::Status::Diverged => JobStatus::Diverged,
            sim::Status::StateViolation => JobStatus::StateViolation,
            sim::Status::Cancelled => JobStatus::Cancelled,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_back_and_match_the_run_endings() {
        let all = [
            JobStatus::Queued,
            JobStatus::Running,
            JobStatus::Completed,
            JobStatus::BarrierCrossed,
            JobStatus::Diverged,
            JobStatus::StateViolation,
            JobStatus::Cancelled,
            JobStatus::Failed,
            JobStatus::Interrupted,
        ];
        for status in all {
            assert_eq!(JobStatus::parse(status.as_str()), Some(status));
            assert_eq!(
                serde_json::to_value(status).unwrap(),
                serde_json::json!(status.as_str())
            );
        }
        assert_eq!(JobStatus::parse("paused"), None);
        for ending in [
            sim::Status::Completed,
            sim::Status::BarrierCrossed,
            sim::Status::Diverged,
            sim::Status::StateViolation,
            sim::Status::Cancelled,
        ] {
            assert_eq!(JobStatus::from(ending).as_str(), ending.as_str());
            assert!(JobStatus::from(ending).is_final());
        }
        assert!(!JobStatus::Interrupted.is_final());
    }
}
