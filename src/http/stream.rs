//! `GET /api/jobs/{id}/stream`: the websocket of docs/wire.md. Each connection reads the
//! job's shared sample buffer from its own cursor, so it first replays what was computed,
//! then follows live, then sends the final frame. It holds at most one frame at a time and
//! never blocks the run or other clients; a client that stops reading is dropped.

use std::time::Duration;

use axum::extract::ws::rejection::WebSocketUpgradeRejection;
use axum::extract::ws::{CloseFrame, Message, WebSocket, WebSocketUpgrade};
use axum::extract::State;
use axum::response::Response;
use futures::{SinkExt, StreamExt};
use tokio::sync::watch;

use super::auth::JobId;
use super::error::{ApiError, ErrorBody, QueryParams};
use super::wire::{samples_binary, samples_frame, Frame, JobView, StreamFormat, StreamQuery};
use super::AppState;
use crate::jobs::Samples;
use crate::sim;

/// The largest number of samples in one frame.
pub const MAX_BATCH: usize = 1000;
/// A client that does not take a frame within this time is disconnected.
const SEND_TIMEOUT: Duration = Duration::from_secs(30);
/// What a stream reads from its client: closes, pings and pongs only (anything else is
/// ignored). The read buffer is sized for them: the websocket library zero-fills its whole
/// read buffer at every read attempt (128 KiB by default; one attempt each time the stream
/// waits for its job's next samples), and a client's message or frame larger than 64 KiB closes the stream instead of
/// being buffered (the default allows 64 MiB).
const READ_BUFFER: usize = 4 << 10;
const MAX_CLIENT_MESSAGE: usize = 64 << 10;

/// Where a stream reads from: a job in memory, or the shared copy of one that ended.
type Source = Samples;

/// Stream a job over a websocket: `hello`, then `samples` frames from sample `from`
/// (default 0) with no gap or repeat, `ensemble_progress` frames for ensembles, and one
/// `final` frame.
#[utoipa::path(get, path = "/api/jobs/{id}/stream", tag = "jobs",
    params(("id" = Uuid, Path, description = "Job id"), StreamQuery),
    responses(
        (status = 101, description = "Switching to the websocket protocol; text frames (Frame) \
            of type `hello`, `samples`, `ensemble_progress` and `final`; with \
            `format=binary` the samples come as binary frames instead: `BSS1`, then \
            little-endian u32 start, count and columns, then the columns as little-endian \
            f64 (docs/wire.md)"),
        (status = 400, description = "Not a websocket upgrade request", body = ErrorBody),
        (status = 404, description = "No such job", body = ErrorBody),
    ))]
pub async fn stream(
    State(state): State<AppState>,
    JobId(id): JobId,
    QueryParams(query): QueryParams<StreamQuery>,
    upgrade: Result<WebSocketUpgrade, WebSocketUpgradeRejection>,
) -> Result<Response, ApiError> {
    // A request that is not an upgrade is answered before any samples are read.
    let upgrade = match upgrade {
        Ok(upgrade) => upgrade,
        Err(rejection) => {
            if state.jobs.get(id).await?.is_none() {
                return Err(ApiError::job_not_found(id));
            }
            return Err(ApiError::bad_request(format!(
                "expected a websocket upgrade: {}",
                rejection.body_text()
            )));
        }
    };
    let Some(source) = state.jobs.samples(id).await? else {
        return Err(ApiError::job_not_found(id));
    };
    let shutdown = state.jobs.shutdown_signal();
    let presets = std::sync::Arc::clone(&state.jobs.config().presets);
    let upgrade = upgrade
        .read_buffer_size(READ_BUFFER)
        .max_message_size(MAX_CLIENT_MESSAGE)
        .max_frame_size(MAX_CLIENT_MESSAGE);
    Ok(upgrade.on_upgrade(move |socket| async move {
        let from = query.from.unwrap_or(0);
        let format = query.format.unwrap_or_default();
        if let Err(reason) = follow(socket, source, shutdown, from, format, presets).await {
            tracing::debug!(%id, reason, "stream ended early");
        }
    }))
}

async fn send(
    sink: &mut futures::stream::SplitSink<WebSocket, Message>,
    message: impl Into<Message>,
) -> Result<(), &'static str> {
    match tokio::time::timeout(SEND_TIMEOUT, sink.send(message.into())).await {
        Ok(Ok(())) => Ok(()),
        Ok(Err(_)) => Err("the client went away"),
        Err(_) => Err("the client stopped reading"),
    }
}

async fn follow(
    socket: WebSocket,
    source: Source,
    mut shutdown: watch::Receiver<bool>,
    from: usize,
    format: StreamFormat,
    presets: std::sync::Arc<crate::presets::LabPresets>,
) -> Result<(), &'static str> {
    let (mut sink, mut incoming) = socket.split();
    let buffer = source.buffer();
    let mut changes = buffer.subscribe();
    let record = source.record();
    let n = record.spec.as_ref().map_or(1, |spec| spec.sim.x0.len());
    let names = sim::column_names(n);
    let mut job = JobView::from(record);
    super::lab::annotate(&mut job, None, &presets);
    let hello = Frame::Hello {
        job: &job,
        names: &names,
    };
    send(&mut sink, hello.to_json()).await?;

    let mut cursor = from;
    let mut progress_seen = 0;
    // A tuning study's evaluations sent so far on this socket.
    let mut tune_sent = 0;
    if let Some(record) = source.stored_record() {
        // A late joiner of an ensemble gets its last progress, as it would have live.
        if let (Some((done, runs)), Some(statistics)) = (record.runs, &record.statistics) {
            let frame = Frame::EnsembleProgress {
                done,
                runs,
                statistics: Some(statistics),
            };
            send(&mut sink, frame.to_json()).await?;
        }
    }
    loop {
        changes.borrow_and_update();
        // Read `closed` before the length: once closed, the length is final.
        let closed = buffer.is_closed();
        let len = buffer.len();
        while cursor < len {
            let end = len.min(cursor + MAX_BATCH);
            let frame = match format {
                StreamFormat::Json => {
                    let columns = buffer.read(cursor, end);
                    Message::Text(samples_frame(cursor, &names, &columns).into())
                }
                // Encoded from the buffer in place: one copy of the samples.
                StreamFormat::Binary => Message::Binary(
                    buffer
                        .with_range(cursor, end, |columns| samples_binary(cursor, columns))
                        .into(),
                ),
            };
            send(&mut sink, frame).await?;
            cursor = end;
        }
        if let Some(((done, runs), statistics)) = source.progress_since(&mut progress_seen) {
            let frame = Frame::EnsembleProgress {
                done,
                runs,
                statistics: statistics.as_ref(),
            };
            send(&mut sink, frame.to_json()).await?;
            if let Some(tune) = source.tune_so_far() {
                if tune.evaluations.len() > tune_sent {
                    let frame = Frame::TuneProgress {
                        from: tune_sent,
                        evaluations: &tune.evaluations[tune_sent..],
                        best: tune.best.as_ref(),
                        budget: tune.budget,
                    };
                    send(&mut sink, frame.to_json()).await?;
                    tune_sent = tune.evaluations.len();
                }
            }
        }
        if closed {
            let record = source.record();
            let view = JobView::from(record.clone());
            let goal = super::lab::grade(&view, &presets);
            let last = Frame::Final {
                status: record.status,
                summary: record.summary.as_ref(),
                error: record.error.as_deref(),
                statistics: record.statistics.as_ref(),
                convergence: record.convergence.as_ref(),
                sweep: record.design.as_ref().and_then(|d| d.sweep()),
                tune: record.design.as_ref().and_then(|d| d.tune()),
                goal: goal.as_ref(),
            };
            send(&mut sink, last.to_json()).await?;
            // A normal closure (1000): the job ended and every frame was sent.
            let frame = CloseFrame {
                code: axum::extract::ws::close_code::NORMAL,
                reason: "the job ended".into(),
            };
            let _ = sink.send(Message::Close(Some(frame))).await;
            return Ok(());
        }
        if buffer.len() > cursor {
            continue;
        }
        // A job that ended as the server shut down (interrupted, or done within the grace)
        // closes its samples before the shutdown is signalled: its final frame goes first.
        if *shutdown.borrow_and_update() {
            if buffer.is_closed() {
                continue;
            }
            return going_away(&mut sink).await;
        }
        tokio::select! {
            changed = changes.changed() => {
                if changed.is_err() {
                    return Err("the job went away");
                }
            }
            message = incoming.next() => match message {
                Some(Err(error)) if too_large(&error) => {
                    let frame = CloseFrame {
                        code: axum::extract::ws::close_code::SIZE,
                        reason: "a client message on a stream is at most 64 KiB".into(),
                    };
                    let _ = sink.send(Message::Close(Some(frame))).await;
                    // The client's close answers it (bounded): a socket dropped with the
                    // rest of the message unread is reset, which can reach the client
                    // before the close frame does.
                    let _ = tokio::time::timeout(Duration::from_secs(1), async {
                        while let Some(Ok(message)) = incoming.next().await {
                            if matches!(message, Message::Close(_)) {
                                break;
                            }
                        }
                    })
                    .await;
                    return Err("the client sent a message past 64 KiB");
                }
                None | Some(Err(_)) | Some(Ok(Message::Close(_))) => return Err("the client closed"),
                Some(Ok(_)) => {}
            },
            // Both may be ready at once: the loop's check above decides, the end first.
            changed = shutdown.changed() => {
                if changed.is_err() {
                    return going_away(&mut sink).await;
                }
            }
        }
    }
}

/// Whether a read failed on a client's message or frame past [`MAX_CLIENT_MESSAGE`] (the
/// socket is sound then, and the client is told why it is closed).
fn too_large(error: &axum::Error) -> bool {
    matches!(
        std::error::Error::source(error).and_then(|e| e.downcast_ref::<tungstenite::Error>()),
        Some(tungstenite::Error::Capacity(_))
    )
}

async fn going_away(
    sink: &mut futures::stream::SplitSink<WebSocket, Message>,
) -> Result<(), &'static str> {
    let frame = CloseFrame {
        code: axum::extract::ws::close_code::AWAY,
        reason: "the server is shutting down".into(),
    };
    let _ = sink.send(Message::Close(Some(frame))).await;
    Err("the server is shutting down")
}
