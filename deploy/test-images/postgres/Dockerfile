# A stand-in for the official postgres image, for a machine that reaches no image registry
# (dev.py test-deploy): Debian's PostgreSQL 15 on the base dev.py makes. It does what
# docker-compose.yml asks of the official image (docker-entrypoint.sh says what).
ARG BASE
FROM ${BASE}
ENV PATH=/usr/lib/postgresql/15/bin:$PATH PGDATA=/var/lib/postgresql/data
RUN mkdir -p /var/run/postgresql "$PGDATA" \
    && chown -R postgres:postgres /var/run/postgresql /var/lib/postgresql && chmod 700 "$PGDATA"
COPY docker-entrypoint.sh /usr/local/bin/
# The server runs as postgres; a new named volume takes the data directory's owner from here.
USER postgres
VOLUME /var/lib/postgresql/data
EXPOSE 5432
# PostgreSQL's fast shutdown, as the official image's.
STOPSIGNAL SIGINT
ENTRYPOINT ["docker-entrypoint.sh"]
CMD ["postgres"]
