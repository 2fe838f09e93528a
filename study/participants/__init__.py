"""The participant flow on the database: enrolment, where each participant is,
what their page shows, completing a step, and a trial's life."""
