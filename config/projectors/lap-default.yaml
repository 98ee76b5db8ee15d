format: thermocell-projector-dialect-v1
name: lap-default
comment: >
  thermocell's default command dialect for a LAP CAD-PRO class projector. LAP's
  remote interface is not public: this dialect is what thermocell's projector
  simulator speaks, not LAP's documented syntax. An integrator must check every
  command and reply below against LAP's interface documentation for the installed
  software version and adapt this file (templates and reply patterns only; no code
  change is needed).
line_end: "\r\n"
commands:
  hello: "VERSION?"
  alignment: "ALIGN?"
  circle: "CIRCLE {x} {y} {z} {size}"
  cross: "CROSS {x} {y} {z} {size}"
  polyline_begin: "POLY {n}"
  polyline_point: "PT {x} {y} {z}"
  polyline_end: "POLYEND"
  blank: "BLANK"
  status: "STATUS?"
replies:
  ok: "^OK.*$"
  error: "^ERR ([0-9]+) ?(.*)$"
  alignment: "^OK ALIGN ([0-9.]+)$"
