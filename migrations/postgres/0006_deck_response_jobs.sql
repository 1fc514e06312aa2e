-- Deck responses of bridge models are computed as jobs: a third job kind.
ALTER TABLE jobs DROP CONSTRAINT jobs_kind_check;
ALTER TABLE jobs ADD CONSTRAINT jobs_kind_check
    CHECK (kind IN ('simulation', 'study', 'deck_response'));
