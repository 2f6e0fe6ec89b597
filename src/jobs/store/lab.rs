//! The store's queries for the lab's pages (SPEC 6.6): the specs of a page of jobs (a
//! listing names what each job changed against its preset) and a member's new token.
//! Beside the other queries of the store, split by what they serve.

use std::collections::HashMap;

use sqlx::Row;
use uuid::Uuid;

use super::Store;
use crate::jobs::owners::{new_token, token_hash};
use crate::sim::SpecInput;

impl Store {
    /// The stored specs of the jobs `ids` (at most a page); a job without a readable spec
    /// is left out.
    pub async fn specs(&self, ids: &[Uuid]) -> sqlx::Result<HashMap<Uuid, SpecInput>> {
        let mut specs = HashMap::new();
        for page in ids.chunks(100) {
            let marks: Vec<String> = (1..=page.len()).map(|k| format!("${k}")).collect();
            let sql = format!(
                "SELECT id, spec FROM jobs WHERE id IN ({})",
                marks.join(", ")
            );
            let mut query = sqlx::query(sqlx::AssertSqlSafe(sql));
            for id in page {
                query = query.bind(id.to_string());
            }
            for row in query.fetch_all(&self.pool).await? {
                let id: String = row.try_get("id")?;
                let spec: Option<String> = row.try_get("spec")?;
                let (Ok(id), Some(spec)) = (id.parse::<Uuid>(), spec) else {
                    continue;
                };
                if let Ok(spec) = serde_json::from_str::<SpecInput>(&spec) {
                    specs.insert(id, spec);
                }
            }
        }
        Ok(specs)
    }

    /// Gives `member` of workspace `workspace` a new token; the old one stops at once.
    /// None when there is no such member.
    pub async fn replace_token(
        &self,
        workspace: &str,
        member: &str,
    ) -> sqlx::Result<Option<String>> {
        let token = new_token();
        let updated =
            sqlx::query("UPDATE tokens SET hash = $1 WHERE workspace_id = $2 AND member = $3")
                .bind(token_hash(&token))
                .bind(workspace)
                .bind(member)
                .execute(&self.pool)
                .await?;
        Ok((updated.rows_affected() > 0).then_some(token))
    }
}
