"""Where a study is kept: the SQLModel tables, the engine and its Alembic
migrations, and the one-transaction helper every write goes through."""
