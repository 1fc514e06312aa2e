//! The HTTP layer: the router (`api`), what every handler shares (`state`, `error`,
//! `auth`, `paging`, `forms`, `openapi`, `request`), and one module per resource.

pub mod api;
pub mod auth;
pub mod bridge_models;
pub mod bridges;
pub mod dashboard;
pub mod error;
pub mod events;
pub mod forms;
pub mod in_service;
pub mod jobs;
pub mod keys;
pub mod openapi;
pub mod operations;
pub mod paging;
pub mod request;
pub mod runs;
pub mod serve;
pub mod simulations;
pub mod slow_body;
pub mod state;
pub mod stream;
pub mod studies;
pub mod uploads;
pub mod vehicles;
pub mod webhooks;
