format: thermocell-plan-v1
? [a, b]
: 1
