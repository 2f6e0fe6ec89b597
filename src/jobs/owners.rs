//! Owners of jobs (SPEC 6.6): workspaces of a teaching lab, their members' tokens and
//! quotas, stored beside the jobs. Tokens are kept as SHA-256 hashes, never in the clear.
//! Without `--auth` nothing here is used: jobs have no owner and there are no quotas.

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use utoipa::ToSchema;
use uuid::Uuid;

use crate::sim::Spec;

/// Who owns a job: a member of a workspace.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, Deserialize, ToSchema)]
pub struct Owner {
    /// The workspace's id.
    pub workspace: String,
    /// The member's name in it: `instructor`, `student-01`, ...
    pub member: String,
}

impl Owner {
    /// The key the fair share of the pool takes turns by.
    pub fn key(owner: Option<&Owner>) -> String {
        owner.map_or_else(String::new, |o| format!("{}/{}", o.workspace, o.member))
    }
}

/// Limits on each member of a workspace (SPEC 6.6); `null` for no limit.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields, default)]
pub struct Quota {
    /// Jobs of one member running at once; more wait their turn in the queue.
    pub max_running: Option<u32>,
    /// Jobs of one member waiting to run; a submission beyond answers 429.
    pub max_queued: Option<u32>,
    /// The cost of one job in member-steps, the same count as the service's job cost
    /// limit (SPEC 2.7): points (a sweep's, a tune's evaluations) x variants x levels'
    /// step factor x (members + fault tables) x time points; beyond answers 429.
    pub max_steps_per_job: Option<u64>,
    /// Samples one run records; beyond answers 429.
    pub max_samples_per_job: Option<u64>,
}

impl Default for Quota {
    /// What a lab workspace gets unless it says otherwise.
    fn default() -> Quota {
        Quota {
            max_running: Some(1),
            max_queued: Some(4),
            max_steps_per_job: Some(100_000_000),
            max_samples_per_job: Some(200_001),
        }
    }
}

/// A limit of a quota that a submission went past.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct QuotaExceeded {
    /// The quota's field name, e.g. `max_queued`.
    pub limit: &'static str,
    pub allowed: u64,
    /// What the submission would have: its steps, samples or the member's queued jobs.
    pub asked: u64,
}

impl std::fmt::Display for QuotaExceeded {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.limit {
            "max_queued" => write!(
                f,
                "quota `max_queued` = {}: you have {} jobs waiting already; try again when one has started",
                self.allowed, self.asked
            ),
            limit => write!(
                f,
                "quota `{limit}` = {}: this job asks for {}",
                self.allowed, self.asked
            ),
        }
    }
}

impl Quota {
    /// The per-job limits for a checked spec.
    pub fn check_job(&self, spec: &Spec) -> Result<(), QuotaExceeded> {
        // The one cost of a job (SPEC 2.7), a study's points and evaluations included.
        let steps = spec.cost;
        if let Some(allowed) = self.max_steps_per_job.filter(|&allowed| steps > allowed) {
            return Err(QuotaExceeded {
                limit: "max_steps_per_job",
                allowed,
                asked: steps,
            });
        }
        let samples = spec.sample_count();
        if let Some(allowed) = self
            .max_samples_per_job
            .filter(|&allowed| samples > allowed)
        {
            return Err(QuotaExceeded {
                limit: "max_samples_per_job",
                allowed,
                asked: samples,
            });
        }
        Ok(())
    }
}

/// Who a member is, as a token says.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum Role {
    /// Everything, workspaces included (`BACKSTEP_ADMIN_TOKEN`).
    Admin,
    /// Every job of the workspace.
    Instructor,
    /// Its own jobs only.
    Student,
}

impl Role {
    pub fn as_str(self) -> &'static str {
        match self {
            Role::Admin => "admin",
            Role::Instructor => "instructor",
            Role::Student => "student",
        }
    }
}

/// A member of a workspace with what its token allows.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Member {
    pub owner: Owner,
    pub workspace_name: String,
    pub role: Role,
    pub quota: Quota,
    /// The lab exercises the member's workspace offers; None: every one.
    pub exercises: Option<Vec<String>>,
}

impl Member {
    /// Whether the member's workspace offers the lab exercise `name`.
    pub fn offers(&self, name: &str) -> bool {
        self.exercises
            .as_ref()
            .is_none_or(|names| names.iter().any(|n| n == name))
    }
}

/// Which jobs a caller sees.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Scope {
    /// Every job (without --auth, and the admin).
    All,
    /// The jobs of one workspace (its instructor).
    Workspace(String),
    /// The jobs of one member (a student).
    Owner(Owner),
}

impl Scope {
    /// Whether a job of `owner` is in the scope.
    pub fn sees(&self, owner: Option<&Owner>) -> bool {
        match self {
            Scope::All => true,
            Scope::Workspace(workspace) => owner.is_some_and(|o| &o.workspace == workspace),
            Scope::Owner(me) => owner == Some(me),
        }
    }
}

impl Member {
    pub fn scope(&self) -> Scope {
        match self.role {
            Role::Admin => Scope::All,
            Role::Instructor => Scope::Workspace(self.owner.workspace.clone()),
            Role::Student => Scope::Owner(self.owner.clone()),
        }
    }
}

/// A workspace (its tokens are known only at creation).
#[derive(Debug, Clone)]
pub struct Workspace {
    pub id: String,
    pub name: String,
    /// Milliseconds since the Unix epoch.
    pub created_at: i64,
    /// When its tokens stop working; None: never.
    pub expires_at: Option<i64>,
    pub quota: Quota,
    /// Member names: `instructor`, then `student-01`, ...
    pub members: Vec<String>,
    /// The lab exercises it offers, by name; None: every one.
    pub exercises: Option<Vec<String>>,
}

/// A new workspace with its tokens, known this once.
#[derive(Debug, Clone)]
pub struct NewWorkspace {
    pub workspace: Workspace,
    pub instructor_token: String,
    /// One per student, in the order of `members` after the instructor.
    pub student_tokens: Vec<String>,
}

/// What a token turned out to be.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum TokenLookup {
    Unknown,
    /// The workspace's tokens stopped working at this time (ms since the epoch).
    Expired(i64),
    Member(Member),
}

/// The hash a token is stored and looked up by.
pub fn token_hash(token: &str) -> String {
    Sha256::digest(token.as_bytes())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// A new random token (244 random bits).
pub(crate) fn new_token() -> String {
    format!("bst_{}{}", Uuid::new_v4().simple(), Uuid::new_v4().simple())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scopes_see_what_their_role_allows() {
        let mine = Owner {
            workspace: "w1".into(),
            member: "student-01".into(),
        };
        let other = Owner {
            workspace: "w1".into(),
            member: "student-02".into(),
        };
        let elsewhere = Owner {
            workspace: "w2".into(),
            member: "student-01".into(),
        };
        let student = Scope::Owner(mine.clone());
        assert!(student.sees(Some(&mine)));
        assert!(!student.sees(Some(&other)));
        assert!(!student.sees(Some(&elsewhere)));
        assert!(!student.sees(None));
        let instructor = Scope::Workspace("w1".into());
        assert!(instructor.sees(Some(&other)));
        assert!(!instructor.sees(Some(&elsewhere)));
        assert!(Scope::All.sees(None));
    }

    #[test]
    fn tokens_are_random_and_hashed_one_way() {
        let (a, b) = (new_token(), new_token());
        assert_ne!(a, b);
        assert_eq!(a.len(), 4 + 64);
        assert_eq!(token_hash(&a), token_hash(&a));
        assert_ne!(token_hash(&a), token_hash(&b));
        // SHA-256 of "abc" (FIPS 180-2, appendix B.1).
        assert_eq!(
            token_hash("abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }
}
