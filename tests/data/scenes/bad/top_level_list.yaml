# expect: <top level>: expected a map of scene sections, got a sequence
# a list instead of a map
- format: 1
