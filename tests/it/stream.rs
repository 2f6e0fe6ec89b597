//! The websocket of docs/wire.md: replay, then live, then the final frame; every sample
//! once and in order; late joiners; stalled clients that must not hold anything up.

use std::time::Duration;

use serde_json::{json, Value};

use crate::helpers::{example1, spawn_app, stream_all};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_stream_carries_every_sample_in_order_then_the_final_frame() {
    let app = spawn_app().await;
    let job = app.submit(&json!({"preset": "example1"})).await;
    let id = job["id"].as_str().unwrap();
    let streamed = stream_all(&app.ws_url(id)).await;

    assert_eq!(streamed.hello["job"]["id"], id);
    assert_eq!(streamed.hello["names"][0], "t");
    assert_eq!(streamed.samples, 5001);
    assert!(
        streamed.frames < 5001 / 2,
        "batches, not a frame per sample"
    );
    let t = streamed.columns["t"].as_array().unwrap();
    for (k, value) in t.iter().enumerate() {
        let expected = k as f64 * 0.01;
        assert!(
            (value.as_f64().unwrap() - expected).abs() < 1e-9,
            "sample {k}: {value}"
        );
    }
    assert_eq!(streamed.last["status"], "completed");
    assert_eq!(streamed.last["summary"]["samples"], 5001);
    assert!(streamed.last["error"].is_null());

    // What was streamed is exactly the stored trajectory.
    let trajectory = app.trajectory(id).await;
    assert_eq!(
        Value::Object(streamed.columns.clone()),
        trajectory["columns"]
    );

    // Joining after the end replays the same samples and the same final frame.
    let late = stream_all(&app.ws_url(id)).await;
    assert_eq!(late.samples, 5001);
    assert_eq!(late.columns, streamed.columns);
    assert_eq!(late.last, streamed.last);
    assert_eq!(late.hello["job"]["status"], "completed");
    app.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn joining_a_running_job_replays_what_was_computed_then_follows_live() {
    let app = spawn_app().await;
    // 400 s at dt = 1 ms: 400 000 steps and 40 001 samples, a fraction of a second of work.
    let job = app
        .submit(&example1(
            json!({"sim": {"t_end": 400.0}, "noise": {"intensity": 0.0}}),
        ))
        .await;
    let id = job["id"].as_str().unwrap();
    let running = app.wait_running(id).await;
    let streamed = stream_all(&app.ws_url(id)).await;
    assert_eq!(streamed.last["status"], "completed", "{}", streamed.last);
    assert_eq!(streamed.samples, 40_001);
    let joined_at = streamed.hello["job"]["progress"]["samples"]
        .as_u64()
        .unwrap();
    assert!(joined_at >= running["progress"]["samples"].as_u64().unwrap());
    let trajectory = app.trajectory(id).await;
    assert_eq!(Value::Object(streamed.columns), trajectory["columns"]);
    app.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_stalled_client_slows_neither_the_run_nor_other_clients() {
    let app = spawn_app().await;
    // 100 001 samples: tens of megabytes of frames, far more than socket buffers hold.
    let job = app
        .submit(&example1(
            json!({"sim": {"t_end": 1000.0}, "noise": {"intensity": 0.0}}),
        ))
        .await;
    let id = job["id"].as_str().unwrap();
    // This client connects and never reads.
    let (stalled, _) = tokio_tungstenite::connect_async(app.ws_url(id))
        .await
        .unwrap();
    let reader = stream_all(&app.ws_url(id)).await;
    assert_eq!(reader.samples, 100_001);
    assert_eq!(reader.last["status"], "completed");
    // The run ended while the stalled client still holds its socket and has read nothing:
    // the run never waited for it.
    let done = app.wait_finished(id).await;
    assert_eq!(done["status"], "completed");
    assert_eq!(done["summary"]["samples"], 100_001);
    drop(stalled);
    app.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_stream_of_an_unknown_job_is_a_404() {
    let app = spawn_app().await;
    let url = app.ws_url("6f1c0c3e-0000-4000-8000-000000000000");
    match tokio_tungstenite::connect_async(url).await {
        Err(tokio_tungstenite::tungstenite::Error::Http(response)) => {
            assert_eq!(response.status(), 404)
        }
        other => panic!("expected a 404, got {other:?}"),
    }
    app.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_ensemble_job_streams_progress_and_ends_with_its_statistics() {
    let app = spawn_app().await;
    let body = example1(json!({"sim": {"t_end": 2.0}, "ensemble": {"runs": 4, "seed": 3}}));
    let job = app.submit(&body).await;
    let id = job["id"].as_str().unwrap();
    let streamed = tokio::time::timeout(Duration::from_secs(30), stream_all(&app.ws_url(id)))
        .await
        .unwrap();
    assert_eq!(streamed.last["status"], "completed", "{}", streamed.last);
    assert_eq!(streamed.last["statistics"]["runs"], 4);
    assert!(streamed.last["statistics"]["variants"]["base"]["output_index"]["mean"].is_number());
    assert!(!streamed.progress.is_empty(), "ensemble_progress frames");
    let last_progress = streamed.progress.last().unwrap();
    assert_eq!(last_progress["runs"], 4);
    let done = app.job(id).await;
    assert_eq!(done["statistics"], streamed.last["statistics"]);
    assert_eq!(done["progress"]["runs"], 4);
    app.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn binary_frames_from_a_sample_carry_the_stored_values_bit_for_bit() {
    use futures::StreamExt;
    use tokio_tungstenite::tungstenite::Message;

    let app = spawn_app().await;
    let job = app.submit(&json!({"preset": "example1"})).await;
    let id = job["id"].as_str().unwrap();
    let whole = stream_all(&app.ws_url(id)).await;
    let names: Vec<String> = whole.hello["names"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_str().unwrap().to_string())
        .collect();
    // A client that saw samples 0..1233 resumes at 1234 and asks for binary frames.
    let url = format!("{}?format=binary&from=1234", app.ws_url(id));
    let (mut socket, _) = tokio_tungstenite::connect_async(&url).await.unwrap();
    let mut next = 1234usize;
    let mut columns: Vec<Vec<f64>> = vec![Vec::new(); names.len()];
    let mut kinds = Vec::new();
    while let Some(message) = socket.next().await {
        match message.unwrap() {
            Message::Binary(bytes) => {
                assert_eq!(&bytes[..4], b"BSS1");
                let word = |i: usize| u32::from_le_bytes(bytes[i..i + 4].try_into().unwrap());
                let (start, count, width) = (word(4) as usize, word(8) as usize, word(12) as usize);
                assert_eq!((start, width), (next, names.len()), "no gap, every column");
                assert_eq!(bytes.len(), 16 + 8 * count * width);
                for (c, column) in columns.iter_mut().enumerate() {
                    column.extend((0..count).map(|k| {
                        let at = 16 + 8 * (c * count + k);
                        f64::from_le_bytes(bytes[at..at + 8].try_into().unwrap())
                    }));
                }
                next += count;
                kinds.push("binary");
            }
            Message::Text(text) => {
                let frame: Value = serde_json::from_str(&text).unwrap();
                assert_ne!(frame["type"], "samples", "samples come as binary frames");
                kinds.push(if frame["type"] == "final" {
                    "final"
                } else {
                    "text"
                });
            }
            Message::Close(_) => break,
            _ => {}
        }
    }
    assert_eq!(kinds.first(), Some(&"text"), "hello first");
    assert_eq!(kinds.last(), Some(&"final"));
    assert_eq!(next, 5001);
    for (name, column) in names.iter().zip(&columns) {
        let json = whole.columns[name].as_array().unwrap();
        for (k, value) in column.iter().enumerate() {
            assert_eq!(
                Some(*value),
                json[1234 + k].as_f64(),
                "{name}[{}]",
                1234 + k
            );
        }
    }
    app.shutdown().await;
}

/// A stream reads only closes, pings and pongs from its client: a small message is ignored,
/// one past 64 KiB closes that stream (as too large: 1009) instead of being buffered, and
/// the job and its other streams go on. The rest of the message is never read, so the
/// client may see the connection reset before the close frame: either ends it, before the
/// job does (a server that buffered the message would send the job's frames to the end).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_client_message_past_64_kib_closes_its_stream_and_nothing_else() {
    use futures::{SinkExt, StreamExt};
    use tokio_tungstenite::tungstenite::protocol::frame::coding::CloseCode;
    use tokio_tungstenite::tungstenite::Message;
    let app = spawn_app().await;
    let job = app
        .submit(&example1(
            json!({"sim": {"t_end": 400.0}, "noise": {"intensity": 0.0}}),
        ))
        .await;
    let id = job["id"].as_str().unwrap();
    let (mut loud, _) = tokio_tungstenite::connect_async(app.ws_url(id))
        .await
        .unwrap();
    loud.send(Message::text("hello")).await.unwrap();
    loud.send(Message::binary(vec![7u8; 65 << 10]))
        .await
        .unwrap();
    let closed = tokio::time::timeout(Duration::from_secs(30), async {
        while let Some(message) = loud.next().await {
            match message {
                Ok(Message::Close(frame)) => return frame.map(|f| f.code),
                Ok(_) => continue,
                Err(_) => return None,
            }
        }
        None
    })
    .await
    .expect("the stream closes");
    assert!(
        matches!(closed, Some(CloseCode::Size) | None),
        "closed as too large (or reset), not {closed:?}"
    );
    // The job ran on, and a quiet client gets all of it.
    let reader = stream_all(&app.ws_url(id)).await;
    assert_eq!(reader.last["status"], "completed", "{}", reader.last);
    assert_eq!(reader.samples, 40_001);
    app.shutdown().await;
}
