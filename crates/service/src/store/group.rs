//! Group commit of document inserts, for both engines (docs/service.md "Group commit, both engines"): one writer task
//! per store takes every insert waiting (up to [`MAX_GROUP`]), commits them in one transaction and
//! answers each request once its row is committed. A group that fails is retried insert by insert,
//! so one bad row fails only its own request. An insert may carry events (a train's, `store::events`):
//! they are written in the same transaction as its row. On SQLite, whose one writer connection serializes
//! every commit, a burst of estimates costs one commit per group instead of one per estimate; on
//! PostgreSQL, the table's insert lock is held through one WAL flush per group.

use std::future::Future;

use tokio::sync::{mpsc, oneshot};
use tokio::task::JoinHandle;

use super::{DriftCheck, NewDriftPassage, NewEvent, StoreError, StoreResult, Table};

/// The most inserts one group commit takes; more wait for the next.
pub(super) const MAX_GROUP: usize = 128;

/// A document insert waiting for the writer task, and where to say how it went.
pub(super) struct PendingInsert {
    pub table: Table,
    pub id: String,
    pub texts: [Option<String>; 2],
    pub created_ms: i64,
    /// Events caused by this row, committed with it.
    pub events: Vec<NewEvent>,
    /// Reference passages weighed in this row (a train's, `store::drift`), committed with it.
    pub passages: Vec<NewDriftPassage>,
    /// Their monitor's event, decided in the transaction (`store::drift::DriftCheck`).
    pub drift: Option<DriftCheck>,
    done: oneshot::Sender<StoreResult<()>>,
}

/// How an engine commits a group of inserts in one transaction.
pub(super) trait GroupCommit: Send + Sync + 'static {
    fn commit(
        &self,
        group: &[PendingInsert],
    ) -> impl Future<Output = Result<(), sqlx::Error>> + Send;
}

/// The writer task of one store and the way to it.
pub(super) struct GroupWriter {
    inserts: mpsc::Sender<PendingInsert>,
    task: JoinHandle<()>,
    engine: &'static str,
}

impl Drop for GroupWriter {
    fn drop(&mut self) {
        self.task.abort();
    }
}

impl GroupWriter {
    /// Starts the writer task (on a tokio runtime); `classify` turns the engine's errors into the
    /// store's (transient or not).
    pub fn start<C: GroupCommit>(
        engine: &'static str,
        committer: C,
        classify: fn(sqlx::Error) -> StoreError,
    ) -> Self {
        let (inserts, rx) = mpsc::channel(4 * MAX_GROUP);
        let task = tokio::spawn(writer_loop(committer, classify, rx));
        Self {
            inserts,
            task,
            engine,
        }
    }

    pub fn stop(&self) {
        self.task.abort();
    }

    /// Inserts a row through the writer task, with whatever other inserts are waiting; returns
    /// once it is committed.
    pub async fn insert(
        &self,
        table: Table,
        id: &str,
        texts: [Option<&str>; 2],
        created_ms: i64,
    ) -> StoreResult<()> {
        self.insert_with_events(table, id, texts, created_ms, Vec::new(), Vec::new(), None)
            .await
    }

    /// [`GroupWriter::insert`] with the events the row causes and the reference passages it
    /// holds, committed in its transaction, and their monitor's event decided there.
    #[allow(clippy::too_many_arguments)]
    pub async fn insert_with_events(
        &self,
        table: Table,
        id: &str,
        texts: [Option<&str>; 2],
        created_ms: i64,
        events: Vec<NewEvent>,
        passages: Vec<NewDriftPassage>,
        drift: Option<DriftCheck>,
    ) -> StoreResult<()> {
        let engine = self.engine;
        let stopped = || StoreError {
            transient: Some("shutting down"),
            detail: format!("storage: the {engine} writer task has stopped"),
        };
        let (done, answer) = oneshot::channel();
        let pending = PendingInsert {
            table,
            id: id.to_string(),
            texts: texts.map(|t| t.map(str::to_string)),
            created_ms,
            events,
            passages,
            drift,
            done,
        };
        self.inserts.send(pending).await.map_err(|_| stopped())?;
        answer.await.map_err(|_| stopped())?
    }
}

/// Takes every insert waiting, commits them together, answers each. When a group fails, each of
/// its inserts is tried alone.
async fn writer_loop<C: GroupCommit>(
    committer: C,
    classify: fn(sqlx::Error) -> StoreError,
    mut rx: mpsc::Receiver<PendingInsert>,
) {
    let mut group = Vec::with_capacity(MAX_GROUP);
    while rx.recv_many(&mut group, MAX_GROUP).await > 0 {
        let results: Vec<StoreResult<()>> =
            if group.len() > 1 && committer.commit(&group).await.is_ok() {
                group.iter().map(|_| Ok(())).collect()
            } else {
                let mut each = Vec::with_capacity(group.len());
                for p in &group {
                    each.push(
                        committer
                            .commit(std::slice::from_ref(p))
                            .await
                            .map_err(classify),
                    );
                }
                each
            };
        for (p, r) in group.drain(..).zip(results) {
            let _ = p.done.send(r); // the request may have gone (timed out): the row stays
        }
    }
}
