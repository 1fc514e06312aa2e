# Multi-stage build of the quakedrive service. The build stage runs the same commands as
# the README (`cargo build --release`, and `cargo test --release` in CI), so CI exercises
# every step that matters here. The image keeps its SQLite data in the volume; set
# DATABASE_URL=postgres://... to use PostgreSQL instead.
FROM rust:1-slim-bookworm AS build
WORKDIR /src
COPY Cargo.toml Cargo.lock ./
COPY src src
COPY migrations migrations
COPY openapi openapi
COPY benches benches
COPY tests tests
RUN cargo build --release --locked --bin quakedrive

FROM debian:bookworm-slim
# The data directory exists in the image, owned by the service user: a volume mounted
# there starts as a copy of it (its owner included), so the non-root service can write.
RUN useradd --system --uid 10001 --home-dir /var/lib/quakedrive --create-home quakedrive \
    && install -d -o quakedrive -g quakedrive -m 0750 /var/lib/quakedrive/data \
    && apt-get update && apt-get install -y --no-install-recommends curl ca-certificates \
    && rm -rf /var/lib/apt/lists/*
COPY --from=build /src/target/release/quakedrive /usr/local/bin/quakedrive
USER quakedrive
ENV QUAKEDRIVE_LISTEN=0.0.0.0:8080 \
    QUAKEDRIVE_DATA_DIR=/var/lib/quakedrive/data
VOLUME ["/var/lib/quakedrive/data"]
EXPOSE 8080
HEALTHCHECK --interval=10s --timeout=3s --start-period=10s --retries=3 \
    CMD curl -fsS http://127.0.0.1:8080/healthz || exit 1
ENTRYPOINT ["quakedrive"]
CMD ["serve"]
