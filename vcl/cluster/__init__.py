"""More than one server process: HAProxy in front of VCL workers (docs/deploy.md).

- `haproxy`: the HAProxy configuration (``templates/haproxy.cfg``) and running HAProxy;
- `workers`: ``vcl serve --workers N``, N worker processes behind HAProxy on one port.
"""
