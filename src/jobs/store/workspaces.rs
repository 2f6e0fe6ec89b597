//! The workspaces and their tokens (SPEC 6.6): the SQL of `owners`' types.

use sqlx::Row;
use uuid::Uuid;

use super::Store;
use crate::jobs::owners::{
    new_token, token_hash, Member, NewWorkspace, Owner, Quota, Role, TokenLookup, Workspace,
};

impl Store {
    /// Creates a workspace with an instructor and `students` students, and their tokens.
    pub async fn create_workspace(
        &self,
        name: &str,
        students: u32,
        quota: &Quota,
        expires_at: Option<i64>,
        exercises: Option<&[String]>,
    ) -> sqlx::Result<Option<NewWorkspace>> {
        let id = Uuid::new_v4().to_string();
        let created_at = crate::jobs::now_ms();
        let mut transaction = self.pool.begin().await?;
        let inserted = sqlx::query(
            "INSERT INTO workspaces (id, name, created_at, expires_at, quota, exercises) \
             VALUES ($1, $2, $3, $4, $5, $6) \
             ON CONFLICT (name) DO NOTHING",
        )
        .bind(&id)
        .bind(name)
        .bind(created_at)
        .bind(expires_at)
        .bind(serde_json::to_string(quota).expect("a quota serialises"))
        .bind(exercises.map(|names| serde_json::to_string(names).expect("names serialise")))
        .execute(&mut *transaction)
        .await?;
        if inserted.rows_affected() == 0 {
            return Ok(None);
        }
        let mut members = vec![("instructor".to_string(), Role::Instructor)];
        let width = students.to_string().len().max(2);
        for k in 1..=students {
            members.push((format!("student-{k:0width$}"), Role::Student));
        }
        let mut tokens = Vec::new();
        for (member, role) in &members {
            let token = new_token();
            sqlx::query(
                "INSERT INTO tokens (hash, workspace_id, role, member) VALUES ($1, $2, $3, $4)",
            )
            .bind(token_hash(&token))
            .bind(&id)
            .bind(role.as_str())
            .bind(member)
            .execute(&mut *transaction)
            .await?;
            tokens.push(token);
        }
        transaction.commit().await?;
        let instructor_token = tokens.remove(0);
        Ok(Some(NewWorkspace {
            workspace: Workspace {
                id,
                name: name.to_string(),
                created_at,
                expires_at,
                quota: quota.clone(),
                members: members.into_iter().map(|(member, _)| member).collect(),
                exercises: exercises.map(<[String]>::to_vec),
            },
            instructor_token,
            student_tokens: tokens,
        }))
    }

    /// Every workspace, oldest first.
    pub async fn workspaces(&self) -> sqlx::Result<Vec<Workspace>> {
        let members = self.backend.workspace_members();
        let rows = sqlx::query(sqlx::AssertSqlSafe(format!(
            "SELECT w.id, w.name, w.created_at, w.expires_at, w.quota, w.exercises, \
             {members} AS members \
             FROM workspaces w ORDER BY w.created_at, w.name"
        )))
        .fetch_all(&self.pool)
        .await?;
        rows.iter().map(workspace).collect()
    }

    /// One workspace.
    pub async fn workspace(&self, id: &str) -> sqlx::Result<Option<Workspace>> {
        Ok(self
            .workspaces()
            .await?
            .into_iter()
            .find(|workspace| workspace.id == id))
    }

    /// Removes a workspace and its tokens; its jobs stay, for the admin. False when there
    /// was no such workspace.
    pub async fn delete_workspace(&self, id: &str) -> sqlx::Result<bool> {
        let deleted = sqlx::query("DELETE FROM workspaces WHERE id = $1")
            .bind(id)
            .execute(&self.pool)
            .await?;
        Ok(deleted.rows_affected() > 0)
    }

    /// The member a token belongs to.
    pub async fn lookup_token(&self, token: &str, now: i64) -> sqlx::Result<TokenLookup> {
        let row = sqlx::query(
            "SELECT t.role, t.member, w.id, w.name, w.expires_at, w.quota, w.exercises \
             FROM tokens t \
             JOIN workspaces w ON w.id = t.workspace_id WHERE t.hash = $1",
        )
        .bind(token_hash(token))
        .fetch_optional(&self.pool)
        .await?;
        let Some(row) = row else {
            return Ok(TokenLookup::Unknown);
        };
        let expires_at: Option<i64> = row.try_get("expires_at")?;
        if let Some(at) = expires_at.filter(|&at| at <= now) {
            return Ok(TokenLookup::Expired(at));
        }
        let role: String = row.try_get("role")?;
        let quota: String = row.try_get("quota")?;
        Ok(TokenLookup::Member(Member {
            owner: Owner {
                workspace: row.try_get("id")?,
                member: row.try_get("member")?,
            },
            workspace_name: row.try_get("name")?,
            role: if role == "instructor" {
                Role::Instructor
            } else {
                Role::Student
            },
            quota: serde_json::from_str(&quota)
                .map_err(|e| sqlx::Error::Decode(format!("workspace quota: {e}").into()))?,
            exercises: exercises(&row)?,
        }))
    }

    /// The `max_running` of every workspace that has one.
    pub async fn running_limits(&self) -> sqlx::Result<Vec<(String, usize)>> {
        Ok(self
            .workspaces()
            .await?
            .into_iter()
            .filter_map(|w| w.quota.max_running.map(|n| (w.id, n as usize)))
            .collect())
    }
}

fn workspace(row: &sqlx::any::AnyRow) -> sqlx::Result<Workspace> {
    let decode =
        |what: &str, e: serde_json::Error| sqlx::Error::Decode(format!("{what}: {e}").into());
    let quota: String = row.try_get("quota")?;
    let members: String = row.try_get("members")?;
    Ok(Workspace {
        id: row.try_get("id")?,
        name: row.try_get("name")?,
        created_at: row.try_get("created_at")?,
        expires_at: row.try_get("expires_at")?,
        quota: serde_json::from_str(&quota).map_err(|e| decode("workspace quota", e))?,
        members: serde_json::from_str(&members).map_err(|e| decode("workspace members", e))?,
        exercises: exercises(row)?,
    })
}

/// The `exercises` of a workspace row (NULL: every exercise).
fn exercises(row: &sqlx::any::AnyRow) -> sqlx::Result<Option<Vec<String>>> {
    let text: Option<String> = row.try_get("exercises")?;
    text.map(|text| {
        serde_json::from_str(&text)
            .map_err(|e| sqlx::Error::Decode(format!("workspace exercises: {e}").into()))
    })
    .transpose()
}
