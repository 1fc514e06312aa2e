//! Uploads that arrive too slowly are cut off: an upload holds one of the few upload
//! slots (`--max-uploads`) while its body arrives, so a sender at a byte a second would
//! hold it until the request timeout and, with a few such senders, refuse every other
//! upload. After a grace period the body must have arrived at the minimum average rate,
//! or the request ends with 408 naming the rate it had.

use std::time::Duration;

use axum::body::Body;
use futures_util::StreamExt;
use tokio::time::Instant;

/// The start of the error text a body cut off by [`at_least`] gives (so that the upload
/// reader can answer 408 rather than a broken body's 400).
pub const TOO_SLOW: &str = "the upload arrived too slowly";

/// Time before the rate counts: a client's first bytes may wait for a connection's
/// slow start, a proxy or a file being opened.
pub const GRACE: Duration = Duration::from_secs(5);

/// `body`, failing once it has arrived at less than `min_bytes_per_s` on average since
/// `start`, after [`GRACE`]. A sender that stops altogether fails at the deadline too
/// (the wait for the next chunk is bounded by it).
pub fn at_least(body: Body, min_bytes_per_s: u64, start: Instant) -> Body {
    if min_bytes_per_s == 0 {
        return body;
    }
    let rate = min_bytes_per_s as f64;
    let stream = futures_util::stream::unfold(
        (body.into_data_stream(), 0_u64, false),
        move |(mut data, received, failed)| async move {
            if failed {
                return None;
            }
            // When the next bytes must have come for the average to hold.
            let deadline = start + GRACE + Duration::from_secs_f64(received as f64 / rate);
            tokio::select! {
                next = data.next() => match next {
                    Some(Ok(chunk)) => {
                        let received = received + chunk.len() as u64;
                        Some((Ok(chunk), (data, received, false)))
                    }
                    Some(Err(e)) => Some((Err(e), (data, received, true))),
                    None => None,
                },
                () = tokio::time::sleep_until(deadline) => {
                    let seconds = start.elapsed().as_secs_f64();
                    let message = format!(
                        "{TOO_SLOW}: {received} bytes in {seconds:.1} s ({:.0} bytes/s); the server needs at least {min_bytes_per_s} bytes/s on average after the first {} s (--min-upload-rate-kib-s)",
                        received as f64 / seconds,
                        GRACE.as_secs()
                    );
                    Some((Err(axum::Error::new(message)), (data, received, true)))
                }
            }
        },
    );
    Body::from_stream(stream)
}

/// The message of a body cut off by [`at_least`], wherever it is in `error`'s chain of
/// sources (the extractors wrap it once or twice).
pub fn cut_off(error: &(dyn std::error::Error + 'static)) -> Option<String> {
    let mut next = Some(error);
    while let Some(e) = next {
        let text = e.to_string();
        if let Some(at) = text.find(TOO_SLOW) {
            return Some(text[at..].to_owned());
        }
        next = e.source();
    }
    None
}
