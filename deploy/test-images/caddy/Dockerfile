# A stand-in for the official caddy image, for a machine that reaches no image registry
# (dev.py test-deploy): Debian's Caddy 2.6 on the base dev.py makes, with the official
# image's layout (its Caddyfile, /data for certificates, /config) and command.
ARG BASE
FROM ${BASE}
ENV XDG_CONFIG_HOME=/config XDG_DATA_HOME=/data
RUN mkdir -p /config/caddy /data/caddy /etc/caddy /srv
VOLUME /config /data
EXPOSE 80 443
WORKDIR /srv
CMD ["caddy", "run", "--config", "/etc/caddy/Caddyfile", "--adapter", "caddyfile"]
