# expect: expected a map of scene sections
# an empty file
