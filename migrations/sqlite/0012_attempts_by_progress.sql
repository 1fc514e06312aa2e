-- Attempts counted as progress deserves: a shard is given up after `--max-attempts`
-- attempts that stored no new run, not after that many starts, so that a long shard
-- whose workers keep crashing but keep storing runs still finishes (an attempt not
-- counted stored at least one run, so a shard of N runs starts at most N + max times).
-- `runs_at_claim` is how many of the shard's runs were stored when its current attempt
-- started; `fruitless_attempts` counts the ended attempts (a lost lease, a store
-- failure, a restart of the embedded database's process) that added none.
-- Same as migrations/postgres/0009.
ALTER TABLE shards ADD COLUMN runs_at_claim INTEGER NOT NULL DEFAULT 0;
ALTER TABLE shards ADD COLUMN fruitless_attempts INTEGER NOT NULL DEFAULT 0;
