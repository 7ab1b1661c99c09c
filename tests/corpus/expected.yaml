# The malformed-input corpus: for each file, what `lexstack check --json [SPEC] FILE` must report.
#   desc       the mistake (also the file's first line, where it has room for a comment)
#   exit       expected exit code (default 1)
#   line/column  1-based position of the mistake (columns count characters), decided by where a
#              user would say the mistake is, not by what the tool prints
#   message    a phrase the first error's message must contain
#   spec       check the scenario together with this bundled spec (path from the repository root)
#   generate   not stored: tests/test_corpus.py writes the file at run time (too large to keep)
#   known_bad  the tool gets this wrong today (the test is a strict xfail); see the reason

text-syntax-missing-paren.stack:
  desc: "the ')' closing joint_limits( is missing; the next statement follows"
  line: 6
  column: 31
  message: "')'"
text-syntax-missing-paren-eof.stack:
  desc: "the last statement's '(' is never closed (end of file)"
  line: 8
  column: 36
  message: "')'"
text-syntax-missing-paren-sensor.stack:
  desc: "the sensor's ')' is missing; a reference statement follows"
  line: 4
  column: 93
  message: "')'"
text-syntax-missing-bracket.stack:
  desc: "a list is closed with ')' instead of ']'"
  line: 6
  column: 59
  message: "']'"
text-syntax-missing-brace.stack:
  desc: "a level block's closing brace is missing before the next level"
  line: 7
  column: 28
  message: "'}'"
text-syntax-missing-brace-eof.stack:
  desc: "the last level block's brace is never closed (end of file)"
  line: 10
  column: 28
  message: "'}'"
text-syntax-unclosed-paren-empty.stack:
  desc: "a '(' opened on the last line, nothing after it"
  line: 8
  column: 15
  message: "end of input"
text-syntax-stray-at.stack:
  desc: "a stray '@' after a statement"
  line: 6
  column: 33
  message: "unexpected character '@'"
text-syntax-stray-semicolon.stack:
  desc: "C habit: a ';' ends the statement"
  line: 2
  column: 10
  message: "';'"
text-syntax-semicolon-separator.stack:
  desc: "';' between arguments instead of ','"
  line: 7
  column: 40
  message: "';'"
text-syntax-colon-separator.stack:
  desc: "YAML habit: 'dt: 10 ms' in the text form"
  line: 3
  column: 21
  message: "':'"
text-syntax-equals-separator.stack:
  desc: "'gain=0.2' instead of 'gain 0.2'"
  line: 6
  column: 24
  message: "'='"
text-syntax-missing-comma.stack:
  desc: "no comma between the sensor and d_min"
  line: 7
  column: 28
  message: "comma"
text-syntax-missing-comma-after-unit.stack:
  desc: "no comma between gain 0.2 /s and weight"
  line: 6
  column: 32
  message: "expected ','"
text-syntax-double-comma.stack:
  desc: "two commas in a row"
  line: 7
  column: 28
  message: "','"
text-syntax-double-dot-number.stack:
  desc: "a number with two decimal points"
  line: 6
  column: 25
  message: "0.2.5"
text-syntax-hex-number.stack:
  desc: "a hexadecimal number"
  line: 4
  column: 57
  message: "0x8"
text-syntax-unit-without-number.stack:
  desc: "a unit with no number before it"
  line: 6
  column: 25
  message: "'/s'"
text-syntax-space-in-unit.stack:
  desc: "the rate written '/ s'"
  line: 7
  column: 51
  message: "unexpected"
text-syntax-unicode-minus.stack:
  desc: "a typographic minus sign (U+2212) pasted from a document"
  line: 6
  column: 40
  message: "unexpected character"
text-syntax-smart-quotes.stack:
  desc: "typographic quotes around a path"
  line: 2
  column: 12
  message: "unexpected character"
text-syntax-unclosed-string.stack:
  desc: "a path whose closing quote is missing"
  line: 2
  column: 12
  message: "string"
text-syntax-misspelled-level.stack:
  desc: "'levle' for 'level'"
  line: 8
  column: 1
  message: "unknown statement 'levle'"
text-syntax-misspelled-reference.stack:
  desc: "'refrence' for 'reference'"
  line: 5
  column: 1
  message: "unknown statement 'refrence'"
text-syntax-misspelled-sensor.stack:
  desc: "'sensr' for 'sensor'"
  line: 4
  column: 1
  message: "unknown statement 'sensr'"
text-syntax-misspelled-control.stack:
  desc: "'contrl' for 'control'"
  line: 3
  column: 1
  message: "unknown statement 'contrl'"
text-syntax-misspelled-robot.stack:
  desc: "'robt' for 'robot'"
  line: 2
  column: 1
  message: "unknown statement 'robt'"
text-syntax-misspelled-uncertainty.stack:
  desc: "'uncertanty' for 'uncertainty'"
  line: 6
  column: 1
  message: "unknown statement 'uncertanty'"
text-syntax-plural-contact.stack:
  desc: "'contacts' (the YAML section) for 'contact'"
  line: 5
  column: 1
  message: "unknown statement 'contacts'"
text-syntax-capitalised-keyword.stack:
  desc: "keywords are lower case"
  line: 7
  column: 1
  message: "unknown statement 'Level'"
text-syntax-colon-assignment.stack:
  desc: "'sensor skin: ...' instead of 'sensor skin = ...'"
  line: 4
  column: 12
  message: "':'"
text-syntax-missing-equals.stack:
  desc: "a reference declared without '='"
  line: 5
  column: 22
  message: "'='"
text-syntax-double-equals.stack:
  desc: "'==' in a declaration"
  line: 4
  column: 14
  message: "'='"
text-syntax-extra-paren.stack:
  desc: "one ')' too many"
  line: 6
  column: 32
  message: "')'"
text-syntax-extra-bracket.stack:
  desc: "one ']' too many"
  line: 6
  column: 56
  message: "']'"
text-syntax-extra-brace.stack:
  desc: "a '}' with no level block open"
  line: 9
  column: 1
  message: "'}'"
text-syntax-call-without-parens.stack:
  desc: "a task without its parentheses"
  line: 6
  column: 20
  message: "'gain'"
text-syntax-hard-after-task.stack:
  desc: "'hard' written after the task instead of after 'level'"
  line: 6
  column: 33
  message: "'hard'"
text-syntax-level-without-task.stack:
  desc: "a level statement with no task"
  line: 8
  column: 6
  message: "end of line"
text-syntax-block-tasks-same-line.stack:
  desc: "two tasks of a block on one line without a comma"
  line: 8
  column: 46
  message: "joint_limits"
text-syntax-trailing-comma-line.stack:
  desc: "a statement continued on the next line outside parentheses"
  line: 3
  column: 18
  message: "end of line"
text-syntax-expr-missing-operand.stack:
  desc: "an expression constraint with nothing right of '>='"
  line: 8
  column: 34
  message: "','"
text-syntax-expr-arrow-operator.stack:
  desc: "'=>' for '>='"
  line: 8
  column: 31
  message: "'>='"
text-syntax-expr-strict-inequality.stack:
  desc: "a strict '>' (only ==, <=, >= and in)"
  line: 8
  column: 31
  message: "'>'"
text-syntax-expr-interval-missing-comma.stack:
  desc: "an interval without its comma"
  line: 8
  column: 29
  message: "'5'"
text-syntax-control-character.stack:
  desc: "an ANSI escape sequence pasted into a link name"
  line: 4
  column: 35
  message: "unexpected character"
yaml-syntax-indent-key.stack.yaml:
  desc: "the 'stack' section is indented under the references"
  line: 10
  column: 4
  message: "indent"
yaml-syntax-indent-mapping.stack.yaml:
  desc: "one key indented deeper than its sibling"
  line: 5
  column: 4
  message: "indent"
yaml-syntax-indent-list-item.stack.yaml:
  desc: "a stack entry indented one space less than the others"
  line: 13
  column: 2
  message: "indent"
yaml-syntax-tab-indent.stack.yaml:
  desc: "a stack entry indented with a tab"
  line: 11
  column: 1
  message: "tab"
yaml-syntax-tab-indent-mapping.stack.yaml:
  desc: "a section indented with tabs"
  line: 4
  column: 1
  message: "tab"
yaml-syntax-duplicate-section.stack.yaml:
  desc: "the 'stack' section written twice"
  line: 14
  column: 1
  message: "duplicate key 'stack'"
yaml-syntax-duplicate-param.stack.yaml:
  desc: "the same parameter twice in a flow mapping"
  line: 11
  column: 34
  message: "duplicate key 'gain'"
yaml-syntax-duplicate-sensor-key.stack.yaml:
  desc: "two sensors under the same key"
  line: 7
  column: 3
  message: "duplicate key 'skin'"
yaml-syntax-undefined-alias.stack.yaml:
  desc: "an alias to an anchor that was never defined"
  line: 11
  column: 26
  message: "default_gain"
yaml-syntax-unclosed-double-quote.stack.yaml:
  desc: "a double quote that is never closed"
  line: 3
  column: 31
  message: "quote"
yaml-syntax-unclosed-single-quote.stack.yaml:
  desc: "a single quote that is never closed"
  line: 12
  column: 32
  message: "quote"
yaml-syntax-unclosed-flow-mapping.stack.yaml:
  desc: "the robot mapping's '}' is missing"
  line: 2
  column: 19
  message: "'}'"
yaml-syntax-unclosed-flow-list.stack.yaml:
  desc: "a list's ']' is missing"
  line: 6
  column: 58
  message: "']'"
yaml-syntax-unclosed-flow-list-eof.stack.yaml:
  desc: "the last line opens a '[' that is never closed"
  line: 13
  column: 70
  message: "']'"
yaml-syntax-missing-colon.stack.yaml:
  desc: "a section name without its ':'"
  line: 3
  column: 8
  message: "':'"
yaml-syntax-no-space-after-colon.stack.yaml:
  desc: "'dt:10 ms' (no space after the colon)"
  line: 5
  column: 5
  message: "':'"
yaml-syntax-double-comma.stack.yaml:
  desc: "two commas in a flow mapping"
  line: 12
  column: 37
  message: "','"
yaml-syntax-bad-escape.stack.yaml:
  desc: "an unknown escape sequence in a double-quoted string"
  line: 12
  column: 36
  message: "escape"
yaml-syntax-at-sign-start.stack.yaml:
  desc: "a value starting with '@' (reserved in YAML)"
  line: 11
  column: 26
  message: "'@'"
yaml-syntax-backtick-start.stack.yaml:
  desc: "a value in backticks (reserved in YAML)"
  line: 11
  column: 26
  message: "'`'"
yaml-syntax-second-document.stack.yaml:
  desc: "a second YAML document in the file"
  line: 10
  column: 1
  message: "document"
yaml-syntax-list-entry-missing-dash.stack.yaml:
  desc: "a stack entry without its '- '"
  line: 13
  column: 3
  message: "indentation"
yaml-syntax-flow-mapping-missing-comma.stack.yaml:
  desc: "no comma between two keys of a flow mapping"
  line: 3
  column: 26
  message: "','"
yaml-syntax-document-is-list.stack.yaml:
  desc: "the spec written as a list of sections"
  line: 2
  column: 1
  message: "mapping"
yaml-syntax-document-is-scalar.stack.yaml:
  desc: "text-form statements in a YAML file"
  line: 2
  column: 1
  message: "mapping"
yaml-syntax-empty.stack.yaml:
  desc: "an empty YAML spec"
  line: 1
  column: 1
  message: "empty"
yaml-syntax-only-comments.stack.yaml:
  desc: "a YAML spec holding only comments"
  line: 1
  column: 1
  message: "empty"
limits-text-nesting-500.stack:
  desc: "500 levels of '[' in a posture"
  line: 5
  column: 94
  message: "nested deeper than 64"
limits-text-nesting-5000.stack:
  desc: "5000 levels of '['"
  line: 5
  column: 94
  message: "nested deeper than 64"
limits-text-nesting-unclosed-5000.stack:
  desc: "5000 '[' never closed"
  line: 5
  column: 94
  message: "nested deeper than 64"
limits-text-expr-parens-5000.stack:
  desc: "5000 levels of '(' in a user expression"
  line: 8
  column: 85
  message: "nested deeper than 64"
limits-text-expr-parens-500.stack:
  desc: "500 levels of '(' in a user expression"
  line: 8
  column: 85
  message: "nested deeper than 64"
limits-yaml-flow-nesting-500.stack.yaml:
  desc: "500 levels of YAML flow lists"
  line: 10
  column: 72
  message: "nested deeper than 64"
limits-yaml-flow-nesting-5000.stack.yaml:
  desc: "5000 levels of YAML flow lists"
  line: 10
  column: 72
  message: "nested deeper than 64"
limits-yaml-flow-mapping-nesting-500.stack.yaml:
  desc: "500 levels of YAML flow mappings"
  line: 10
  column: 264
  message: "nested deeper than 64"
limits-yaml-quoted-nesting-500.stack.yaml:
  desc: "500 levels of '[' inside a quoted YAML list"
  line: 11
  column: 89
  message: "nested deeper than 64"
limits-yaml-quoted-nesting-5000.stack.yaml:
  desc: "5000 levels of '[' inside a double-quoted YAML list"
  line: 11
  column: 89
  message: "nested deeper than 64"
limits-yaml-quoted-expr-nesting.stack.yaml:
  desc: "2000 levels of '(' in a YAML expression string"
  line: 13
  column: 99
  message: "nested deeper than 64"
limits-yaml-block-nesting-5000.stack.yaml:
  desc: "5000 compact block lists on one line: '- - - ... 0'"
  line: 11
  column: 127
  message: "nested"
limits-yaml-block-nesting-500.stack.yaml:
  desc: "500 compact block lists on one line"
  line: 11
  column: 127
  message: "nested"
limits-huge-integer-cells.stack:
  desc: "a 400-digit cell count"
  line: 4
  column: 57
  message: "too large for an integer"
limits-huge-integer-cells.stack.yaml:
  desc: "a 400-digit cell count in YAML"
  line: 6
  column: 51
  message: "too large for an integer"
limits-integer-2pow53-plus-1.stack:
  desc: "2^53 + 1 cells, one past the documented bound"
  line: 4
  column: 57
  message: "9007199254740993"
limits-huge-exponent-gain.stack:
  desc: "1e999 overflows to infinity"
  line: 6
  column: 25
  message: "finite"
limits-huge-float-digits-dt.stack:
  desc: "a 400-digit control period, beyond any float"
  line: 3
  column: 22
  message: "finite"
limits-huge-integer-faces.stack.yaml:
  desc: "a 300-digit number of pyramid faces"
  line: 26
  column: 67
  message: "too large for an integer"
limits-yaml-alias-bomb.stack.yaml:
  desc: "a billion-laughs alias bomb in an extra section"
  line: 15
  column: 58
  message: "expands to more than"
limits-yaml-alias-bomb-top.stack.yaml:
  desc: "a billion-laughs alias bomb at the top level"
  line: 18
  column: 56
  message: "expands to more than"
scenario-alias-bomb.yaml:
  desc: "a billion-laughs alias bomb in a scenario"
  line: 19
  column: 56
  message: "expands to more than"
limits-latin1-comment.stack:
  desc: "a Latin-1 'é' in a comment on line 4"
  line: 4
  column: 6
  message: "not UTF-8"
limits-latin1-value.stack.yaml:
  desc: "a Latin-1 reference name"
  line: 8
  column: 6
  message: "not UTF-8"
limits-latin1-scenario.yaml:
  desc: "Latin-1 text in a scenario description"
  line: 3
  column: 16
  message: "not UTF-8"
limits-invalid-utf8-byte-ff.stack:
  desc: "a 0xff byte inside a statement"
  line: 3
  column: 25
  message: "not UTF-8"
limits-truncated-utf8-eof.stack:
  desc: "the file ends inside a UTF-8 sequence"
  line: 9
  column: 6
  message: "not UTF-8"
limits-utf16-bom.stack:
  desc: "a spec saved as UTF-16 (byte-order mark FF FE)"
  line: 1
  column: 1
  message: "not UTF-8"
limits-png-header.stack:
  desc: "a PNG image renamed to .stack"
  line: 1
  column: 1
  message: "not UTF-8"
limits-nul-byte.stack:
  desc: "a NUL byte inside a statement"
  line: 4
  column: 25
  message: "x00"
limits-nul-byte.stack.yaml:
  desc: "a NUL byte inside a YAML value"
  line: 3
  column: 31
  message: "x00"
limits-nul-byte-scenario.yaml:
  desc: "NUL bytes in a scenario"
  line: 3
  column: 14
  message: "x00"
limits-nul-bytes-only.stack:
  desc: "a file of NUL bytes"
  line: 1
  column: 1
  message: "x00"
limits-huge-integer-seed.yaml:
  desc: "a 400-digit seed"
  line: 6
  column: 7
  message: "too large for an integer"
limits-integer-2pow53-plus-1-seed.yaml:
  desc: "a seed of 2^53 + 1"
  line: 6
  column: 7
  message: "too large for an integer"
limits-huge-integer-model-errors-seed.yaml:
  desc: "a 400-digit model_errors seed"
  line: 15
  column: 34
  message: "too large for an integer"
limits-huge-integer-cell.yaml:
  desc: "a 400-digit cell index in a sensor fault"
  line: 15
  column: 38
  message: "too large for an integer"
spec-unknown-task-kind.stack:
  desc: "'joint_limit' for 'joint_limits'"
  line: 6
  column: 7
  message: "unknown task kind 'joint_limit'"
spec-unknown-task-kind-invented.stack:
  desc: "a task kind that does not exist"
  line: 7
  column: 7
  message: "unknown task kind 'collision_avoidance'"
spec-unknown-task-kind-in-block.stack:
  desc: "a misspelled task inside a level block"
  line: 14
  column: 3
  message: "unknown task kind 'join_limits'"
spec-unknown-sensor-kind.stack:
  desc: "'proximity_rng' for 'proximity_ring'"
  line: 4
  column: 15
  message: "proximity_rng"
spec-unknown-reference-kind.stack:
  desc: "'joint_trajectroy' for 'joint_trajectory'"
  line: 5
  column: 24
  message: "joint_trajectroy"
spec-unknown-contact-kind.stack:
  desc: "a contact kind that does not exist"
  line: 5
  column: 22
  message: "foot"
spec-unknown-uncertainty-kind.stack:
  desc: "'polytop' for 'polytope'"
  line: 6
  column: 21
  message: "polytop"
spec-sensor-kind-as-task.stack:
  desc: "a sensor kind used as a task"
  line: 6
  column: 7
  message: "unknown task kind"
spec-unknown-parameter.stack:
  desc: "'gian' for 'gain'"
  line: 6
  column: 20
  message: "unknown parameter 'gian'"
spec-unknown-parameter-sensor.stack:
  desc: "'radious' for 'radius'"
  line: 4
  column: 60
  message: "unknown parameter 'radious'"
spec-unknown-parameter-dmin.stack:
  desc: "'dmin' for 'd_min'"
  line: 7
  column: 29
  message: "unknown parameter 'dmin'"
spec-unknown-parameter-control.stack:
  desc: "'period' for 'dt'"
  line: 3
  column: 19
  message: "unknown parameter 'period'"
spec-unknown-parameter-robot.stack:
  desc: "'bas' for 'base'"
  line: 2
  column: 12
  message: "unknown parameter 'bas'"
spec-gain-in-metres.stack:
  desc: "a gain given in metres"
  line: 6
  column: 25
  message: "length"
spec-dmin-in-milliseconds.stack:
  desc: "d_min in ms (a typo for mm)"
  line: 7
  column: 35
  message: "duration"
spec-dt-in-millimetres.stack:
  desc: "the control period in mm (typo for ms)"
  line: 3
  column: 22
  message: "length"
spec-radius-in-degrees.stack:
  desc: "a radius in degrees"
  line: 4
  column: 67
  message: "angle"
spec-cone-in-millimetres.stack:
  desc: "an IR cone half-angle in mm"
  line: 4
  column: 108
  message: "length"
spec-acceleration-in-speed-units.stack:
  desc: "an acceleration bound in rad/s"
  line: 13
  column: 27
  message: "angular speed"
spec-kp-as-rate.stack:
  desc: "a torque-mode stiffness in /s instead of /s^2"
  line: 20
  column: 69
  message: "rate"
spec-mu-with-unit.stack:
  desc: "a friction coefficient given a unit"
  line: 4
  column: 124
  message: "force"
spec-weight-with-unit.stack:
  desc: "a task weight given a unit"
  line: 21
  column: 39
  message: "rate"
spec-list-unit-wrong.stack:
  desc: "corner points in degrees"
  line: 5
  column: 119
  message: "angle"
spec-unknown-unit.stack:
  desc: "'mmm' for 'mm'"
  line: 7
  column: 35
  message: "unknown unit 'mmm'"
spec-unknown-unit-sec.stack:
  desc: "'/sec' for '/s'"
  line: 6
  column: 25
  message: "unknown unit '/sec'"
spec-unknown-unit-msec.stack:
  desc: "'msec' for 'ms'"
  line: 3
  column: 22
  message: "unknown unit 'msec'"
spec-unknown-unit-inch.stack:
  desc: "imperial units"
  line: 4
  column: 67
  message: "unknown unit 'inch'"
spec-unknown-unit-cubed.stack:
  desc: "'rad/s^3' (a jerk) where an acceleration goes"
  line: 13
  column: 27
  message: "is an angular jerk, but this parameter is an angular acceleration"
spec-unknown-unit-capital.stack:
  desc: "units are case sensitive"
  line: 4
  column: 89
  message: "unknown unit 'CM'"
spec-gain-nan.stack:
  desc: "NaN as a gain"
  line: 6
  column: 25
  message: "'nan' is not allowed"
spec-gain-NaN-capitalised.stack:
  desc: "'NaN' as a gain"
  line: 6
  column: 25
  message: "not allowed"
spec-dmin-inf.stack:
  desc: "infinity as d_min"
  line: 7
  column: 35
  message: "'inf' is not allowed"
spec-dmin-minus-inf.stack:
  desc: "minus infinity as d_min"
  line: 7
  column: 36
  message: "'inf'"
spec-dt-nan.stack:
  desc: "NaN as the control period"
  line: 3
  column: 22
  message: "'nan' is not allowed"
spec-posture-nan-entry.stack:
  desc: "NaN inside a joint posture"
  line: 6
  column: 38
  message: "'nan'"
spec-reserved-sensor-name.stack:
  desc: "'level' as a sensor name"
  line: 4
  column: 8
  message: "keyword"
spec-reserved-reference-name.stack:
  desc: "'robot' as a reference name"
  line: 5
  column: 11
  message: "keyword"
spec-reserved-task-name.stack:
  desc: "'control' as a task name"
  line: 8
  column: 7
  message: "keyword"
spec-reserved-level-name.stack:
  desc: "'expr' as a level name"
  line: 19
  column: 7
  message: "keyword"
spec-reserved-contact-name.stack:
  desc: "'true' as a contact name"
  line: 5
  column: 9
  message: "keyword"
spec-reserved-uncertainty-name.stack:
  desc: "'in' as an uncertainty name"
  line: 6
  column: 13
  message: "keyword"
spec-name-with-trailing-dash.stack:
  desc: "a name ending in '-'"
  line: 4
  column: 12
  message: "'-'"
spec-name-starting-with-digit.stack:
  desc: "a name starting with a digit"
  line: 6
  column: 11
  message: "expected a name"
spec-unknown-link.stack:
  desc: "'upper_arm_lnk' for 'upper_arm_link'"
  line: 4
  column: 35
  message: "unknown link 'upper_arm_lnk'"
spec-unknown-link-cover.stack:
  desc: "a misspelled link in a link cover"
  line: 4
  column: 49
  message: "unknown link 'forarm_link'"
spec-unknown-link-cell-list.stack:
  desc: "a misspelled link in an explicit cell"
  line: 4
  column: 31
  message: "unknown link 'wrist_3_lnk'"
spec-unknown-link-distance-damper.stack:
  desc: "a link name shortened"
  line: 8
  column: 50
  message: "unknown link 'upper_arm'"
spec-unknown-frame.stack:
  desc: "'tool1' for 'tool0'"
  line: 9
  column: 30
  message: "unknown frame 'tool1'"
spec-unknown-frame-sole.stack:
  desc: "a contact on a frame Talos does not have (a contact sits on a link)"
  line: 4
  column: 32
  message: "unknown link 'left_foot'"
spec-unknown-frame-expr.stack:
  desc: "'tool_0' for 'tool0'"
  line: 8
  column: 21
  message: "unknown frame 'tool_0'"
spec-unknown-joint-waypoint.stack:
  desc: "a misspelled joint name in a waypoint"
  line: 5
  column: 51
  message: "elbow_jont"
spec-unknown-joint-pattern.stack:
  desc: "a joint pattern that matches no joint"
  line: 6
  column: 55
  message: "elbow_jnt"
spec-unknown-sensor.stack:
  desc: "'skn' for 'skin'"
  line: 7
  column: 23
  message: "undeclared sensor 'skn'"
spec-unknown-reference.stack:
  desc: "'trajectroy' for 'trajectory'"
  line: 8
  column: 15
  message: "undeclared reference 'trajectroy'"
spec-unknown-target.stack:
  desc: "frame_position's target names an undeclared reference"
  line: 20
  column: 58
  message: "goal"
spec-unknown-contact.stack:
  desc: "an undeclared contact"
  line: 9
  column: 35
  message: "undeclared contact 'right_foot'"
spec-unknown-uncertainty.stack:
  desc: "robust names an undeclared polytope"
  line: 17
  column: 49
  message: "undeclared uncertainty 'link'"
spec-unknown-srdf-state.stack:
  desc: "'half_siting' for the SRDF state 'half_sitting'"
  line: 7
  column: 31
  message: "half_siting"
spec-waypoint-too-few-values.stack:
  desc: "a 3-value waypoint for the 6-joint UR5"
  line: 5
  column: 51
  message: "3 joint values"
spec-waypoint-too-many-values.stack:
  desc: "the second waypoint has 7 values"
  line: 5
  column: 80
  message: "7 joint values"
spec-posture-wrong-size.stack:
  desc: "a 5-value posture for the UR5"
  line: 6
  column: 34
  message: "5 joint values"
spec-gain-negative.stack:
  desc: "a negative gain"
  line: 6
  column: 25
  message: "'gain' must be > 0"
spec-gain-zero.stack:
  desc: "a zero damper gain"
  line: 7
  column: 47
  message: "must be > 0"
spec-dt-zero.stack:
  desc: "a zero control period"
  line: 3
  column: 22
  message: "'dt' must be ≥ 0.01 ms"
spec-dt-negative.stack:
  desc: "a negative control period"
  line: 3
  column: 22
  message: "'dt' must be ≥ 0.01 ms"
spec-cells-zero.stack:
  desc: "a ring of zero cells"
  line: 4
  column: 57
  message: "cells"
spec-cells-negative.stack:
  desc: "a negative number of cells"
  line: 4
  column: 57
  message: "cells"
spec-cells-fractional.stack:
  desc: "8.5 cells"
  line: 4
  column: 57
  message: "integer"
spec-cells-with-unit.stack:
  desc: "a cell count with a unit"
  line: 4
  column: 57
  message: "integer"
spec-radius-negative.stack:
  desc: "a negative ring radius"
  line: 4
  column: 67
  message: "radius"
spec-range-zero.stack:
  desc: "a sensor with zero range"
  line: 4
  column: 89
  message: "range"
spec-rays-zero.stack:
  desc: "zero rays per cell"
  line: 4
  column: 100
  message: "rays"
spec-dmin-negative.stack:
  desc: "a negative safety distance"
  line: 7
  column: 35
  message: "d_min"
spec-dmin-above-range.stack:
  desc: "d_min larger than the sensor range"
  line: 7
  column: 35
  message: "range"
spec-mu-negative.stack:
  desc: "a negative friction coefficient"
  line: 4
  column: 124
  message: "mu"
spec-mass-error-100.stack:
  desc: "a mass error of 100 %"
  line: 6
  column: 42
  message: "'mass' must be"
spec-mass-error-150.stack:
  desc: "a mass error of 150 %"
  line: 6
  column: 42
  message: "'mass' must be"
spec-mass-error-negative.stack:
  desc: "a negative mass error"
  line: 6
  column: 42
  message: "'mass' must be"
spec-com-error-negative.stack:
  desc: "a negative CoM error"
  line: 6
  column: 52
  message: "'com' must be"
spec-weight-negative.stack:
  desc: "a negative task weight"
  line: 21
  column: 39
  message: "weight"
spec-pyramid-faces-two.stack:
  desc: "a friction pyramid with 2 faces"
  line: 16
  column: 48
  message: "faces"
spec-acceleration-max-negative.stack:
  desc: "a negative acceleration bound"
  line: 13
  column: 27
  message: "max"
spec-margin-negative.stack:
  desc: "a negative support margin"
  line: 17
  column: 63
  message: "margin"
spec-duplicate-level-name.stack:
  desc: "two levels named 'constraints'"
  line: 19
  column: 7
  message: "duplicate level name 'constraints'"
spec-duplicate-task-name.stack:
  desc: "two unnamed posture tasks (both named 'posture')"
  line: 9
  column: 7
  message: "duplicate task name 'posture'"
spec-duplicate-sensor.stack:
  desc: "two sensors named 'skin'"
  line: 5
  column: 8
  message: "duplicate sensor name 'skin'"
spec-duplicate-reference.stack:
  desc: "the reference declared twice"
  line: 6
  column: 11
  message: "duplicate reference name 'trajectory'"
spec-duplicate-contact.stack:
  desc: "two contacts named 'left_sole'"
  line: 5
  column: 9
  message: "duplicate contact name 'left_sole'"
spec-duplicate-robot.stack:
  desc: "a second robot statement"
  line: 3
  column: 1
  message: "robot declared twice"
spec-duplicate-control.stack:
  desc: "a second control statement"
  line: 4
  column: 1
  message: "control declared twice"
spec-duplicate-parameter.stack:
  desc: "gain given twice"
  line: 6
  column: 33
  message: "'gain' given twice"
spec-unknown-robot.stack:
  desc: "'ur55' for 'ur5'"
  line: 2
  column: 7
  message: "unknown robot model 'ur55'"
spec-unknown-robot-case.stack:
  desc: "'UR5' in capitals"
  line: 2
  column: 7
  message: "unknown robot model 'UR5'"
spec-robot-file-missing.stack:
  desc: "a URDF file that does not exist"
  line: 2
  column: 12
  message: "no_such_arm.urdf"
spec-robot-missing.stack:
  desc: "no robot statement"
  line: 1
  column: 1
  message: "missing robot"
spec-control-missing.stack:
  desc: "no control statement"
  line: 1
  column: 1
  message: "missing control"
spec-base-choice.stack:
  desc: "base 'flying'"
  line: 2
  column: 17
  message: "flying"
spec-mode-choice.stack:
  desc: "control mode 'speed'"
  line: 3
  column: 9
  message: "speed"
spec-axis-choice.stack:
  desc: "ring axis 'w'"
  line: 4
  column: 100
  message: "'w'"
spec-friction-model-choice.stack:
  desc: "friction model 'cones'"
  line: 16
  column: 48
  message: "cones"
spec-bool-yes.stack:
  desc: "'yes' for a boolean"
  line: 7
  column: 66
  message: "yes"
spec-cells-as-name.stack:
  desc: "the cell count spelt out"
  line: 4
  column: 57
  message: "eight"
spec-position-two-values.stack:
  desc: "a 2-vector position"
  line: 7
  column: 42
  message: "got 2"
spec-corner-two-values.stack:
  desc: "a corner point with two coordinates"
  line: 5
  column: 73
  message: "got 2"
spec-normal-zero.stack:
  desc: "a cell normal of length zero"
  line: 4
  column: 75
  message: "normal"
spec-missing-required-dmin.stack:
  desc: "velocity_damper without d_min"
  line: 7
  column: 7
  message: "missing required parameter 'd_min'"
spec-missing-required-dt.stack:
  desc: "control without dt"
  line: 3
  column: 1
  message: "dt"
spec-missing-required-mu.stack:
  desc: "a sole without mu"
  line: 5
  column: 22
  message: "mu"
spec-missing-required-range.stack:
  desc: "a ring without range"
  line: 4
  column: 15
  message: "range"
spec-empty-stack.stack:
  desc: "a spec without any level"
  line: 1
  column: 1
  message: "empty stack"
spec-empty-file.stack:
  desc: "an empty text spec"
  line: 1
  column: 1
  message: "missing robot"
spec-torque-task-in-velocity-mode.stack:
  desc: "torque_limits in a velocity stack"
  line: 8
  column: 7
  message: "not available in velocity mode"
spec-damper-in-torque-mode.stack:
  desc: "a velocity-mode damper in a torque stack"
  line: 22
  column: 3
  message: "not available in torque mode"
spec-gain-in-torque-mode.stack:
  desc: "a velocity gain on a torque-mode task"
  line: 21
  column: 20
  message: "kp"
spec-floating-tasks-fixed-base.stack:
  desc: "contacts (the first task using them) on a fixed-base robot"
  line: 9
  column: 3
  message: "floating"
spec-polytope-twice-in-robust.stack:
  desc: "a polytope named twice in robust"
  line: 17
  column: 57
  message: "listed twice"
spec-polytope-pattern-matches-nothing.stack:
  desc: "a link pattern that matches no link"
  line: 6
  column: 31
  message: "lag_*"
spec-link-in-two-polytopes.stack:
  desc: "a link in two polytopes"
  line: 7
  column: 30
  message: "leg_"
spec-expr-unknown-function.stack:
  desc: "'nrm' for 'norm'"
  line: 8
  column: 12
  message: "nrm"
spec-expr-unknown-atom.stack:
  desc: "'pos' for 'position'"
  line: 8
  column: 12
  message: "pos"
spec-expr-unknown-variable.stack:
  desc: "a variable the language does not have"
  line: 8
  column: 12
  message: "qdot"
spec-expr-wrong-unit-angle.stack:
  desc: "an angle bounding a height"
  line: 8
  column: 34
  message: "angle"
spec-expr-wrong-unit-q.stack:
  desc: "a revolute joint bounded in cm"
  line: 8
  column: 20
  message: "length"
spec-expr-add-time-to-length.stack:
  desc: "a duration added to a length"
  line: 8
  column: 21
  message: "duration"
spec-expr-unknown-unit.stack:
  desc: "'cms' in an expression"
  line: 8
  column: 22
  message: "unknown unit 'cms'"
spec-expr-index-out-of-range.stack:
  desc: "rotation index 3 of a 3x3 matrix"
  line: 8
  column: 28
  message: "out of range"
spec-expr-q-index-out-of-range.stack:
  desc: "q[6] on a 6-joint robot (indices 0..5)"
  line: 8
  column: 14
  message: "out of range"
spec-expr-too-many-indices.stack:
  desc: "two indices on a vector"
  line: 8
  column: 19
  message: "ind"
spec-expr-wrong-arg-count.stack:
  desc: "norm with two arguments"
  line: 8
  column: 12
  message: "norm"
spec-expr-not-a-constraint.stack:
  desc: "an expression without a comparison"
  line: 8
  column: 18
  message: "'<='"
spec-expr-nan.stack:
  desc: "NaN in an expression"
  line: 8
  column: 22
  message: "not allowed"
spec-expr-missing-gain.stack:
  desc: "a velocity-mode expression task without a gain"
  line: 8
  column: 7
  message: "gain"
yaml-unknown-section.stack.yaml:
  desc: "'refrences' for 'references'"
  line: 7
  column: 1
  message: "unknown section 'refrences'"
yaml-unknown-task-kind.stack.yaml:
  desc: "'postur' for 'posture'"
  line: 13
  column: 5
  message: "unknown task kind 'postur'"
yaml-unknown-parameter.stack.yaml:
  desc: "'gian' for 'gain'"
  line: 11
  column: 20
  message: "unknown parameter 'gian'"
yaml-gain-in-metres.stack.yaml:
  desc: "a gain in metres"
  line: 11
  column: 26
  message: "length"
yaml-dmin-in-milliseconds.stack.yaml:
  desc: "d_min in ms"
  line: 12
  column: 45
  message: "duration"
yaml-unknown-unit.stack.yaml:
  desc: "'msec' for 'ms'"
  line: 3
  column: 31
  message: "unknown unit 'msec'"
yaml-quoted-unknown-unit.stack.yaml:
  desc: "a quoted quantity with an unknown unit"
  line: 3
  column: 31
  message: "unknown unit 'msec'"
yaml-gain-nan.stack.yaml:
  desc: "YAML's .nan as a gain"
  line: 11
  column: 26
  message: "finite"
yaml-gain-inf.stack.yaml:
  desc: "YAML's .inf as a gain"
  line: 11
  column: 26
  message: "finite"
yaml-dmin-minus-inf.stack.yaml:
  desc: "-inf mm as d_min"
  line: 12
  column: 45
  message: "'-inf mm'"
yaml-dt-nan-unit.stack.yaml:
  desc: "nan ms as dt"
  line: 3
  column: 31
  message: "'nan ms'"
yaml-reserved-reference-name.stack.yaml:
  desc: "'level' as a reference name in YAML"
  line: 10
  column: 3
  message: "keyword"
yaml-reserved-task-name.stack.yaml:
  desc: "'hard' as a task name in YAML"
  line: 13
  column: 21
  message: "keyword"
yaml-name-with-space.stack.yaml:
  desc: "a reference name with a space"
  line: 8
  column: 3
  message: "not a valid reference name"
yaml-name-trailing-dot.stack.yaml:
  desc: "a sensor name ending in '.'"
  line: 5
  column: 3
  message: "not a valid sensor name"
yaml-unknown-link.stack.yaml:
  desc: "'upper_arm_lnk' for 'upper_arm_link'"
  line: 6
  column: 28
  message: "unknown link 'upper_arm_lnk'"
yaml-unknown-link-cover.stack.yaml:
  desc: "a link that does not exist in a cover"
  line: 6
  column: 41
  message: "unknown link 'elbow_link'"
yaml-unknown-sensor.stack.yaml:
  desc: "'skins' for 'skin'"
  line: 12
  column: 32
  message: "undeclared sensor 'skins'"
yaml-unknown-reference.stack.yaml:
  desc: "'traj' for 'trajectory'"
  line: 13
  column: 26
  message: "undeclared reference 'traj'"
yaml-waypoint-wrong-size.stack.yaml:
  desc: "a 7-value waypoint in YAML"
  line: 9
  column: 40
  message: "7 joint values"
yaml-waypoint-quoted-wrong-size.stack.yaml:
  desc: "a quoted 3-value waypoint"
  line: 9
  column: 40
  message: "3 joint values"
yaml-unknown-joint-waypoint.stack.yaml:
  desc: "a waypoint naming a joint that does not exist"
  line: 9
  column: 37
  message: "elbow"
yaml-gain-negative.stack.yaml:
  desc: "a negative gain"
  line: 11
  column: 26
  message: "'gain' must be > 0"
yaml-mass-error-100.stack.yaml:
  desc: "a mass error of 100 %"
  line: 11
  column: 36
  message: "'mass' must be"
yaml-mass-error-fraction-1.stack.yaml:
  desc: "a mass error of 1.0 (a bare fraction: 100 %)"
  line: 11
  column: 36
  message: "'mass' must be"
yaml-duplicate-level-name.stack.yaml:
  desc: "two levels named 'constraints'"
  line: 27
  column: 12
  message: "duplicate level name"
yaml-duplicate-task-name.stack.yaml:
  desc: "a posture named like the frame_position task"
  line: 33
  column: 25
  message: "reach"
yaml-unknown-robot.stack.yaml:
  desc: "'ur6'"
  line: 2
  column: 16
  message: "unknown robot model 'ur6'"
yaml-stack-not-a-list.stack.yaml:
  desc: "the stack written as a mapping"
  line: 11
  column: 3
  message: "list"
yaml-task-params-as-list.stack.yaml:
  desc: "task parameters given as a list"
  line: 11
  column: 19
  message: "named arguments"
yaml-cells-fractional.stack.yaml:
  desc: "8.5 cells"
  line: 6
  column: 51
  message: "integer"
yaml-cells-bool.stack.yaml:
  desc: "a boolean cell count"
  line: 6
  column: 51
  message: "int"
yaml-relative-not-bool.stack.yaml:
  desc: "'maybe' for a boolean"
  line: 14
  column: 53
  message: "maybe"
yaml-hard-not-bool.stack.yaml:
  desc: "'always' for a boolean"
  line: 17
  column: 11
  message: "always"
yaml-level-missing-tasks.stack.yaml:
  desc: "a level entry without tasks"
  line: 27
  column: 5
  message: "tasks"
yaml-expr-unknown-function.stack.yaml:
  desc: "'nrm' in a YAML expression"
  line: 13
  column: 25
  message: "nrm"
yaml-expr-wrong-unit.stack.yaml:
  desc: "a duration bounding a height in YAML"
  line: 13
  column: 35
  message: "duration"
yaml-expr-syntax.stack.yaml:
  desc: "'=>' in a YAML expression"
  line: 13
  column: 32
  message: "'>='"
yaml-floating-task-fixed-base.stack.yaml:
  desc: "contacts on talos without a floating base"
  line: 19
  column: 9
  message: "floating"
yaml-corners-two-values.stack.yaml:
  desc: "a 2-value corner"
  line: 6
  column: 45
  message: "got 2"
scenario-unknown-key.yaml:
  desc: "'duraton' for 'duration'"
  line: 5
  column: 1
  message: "unknown scenario section 'duraton'"
scenario-unknown-key-obstacles.yaml:
  desc: "'obstacle' for 'obstacles'"
  line: 13
  column: 1
  message: "unknown scenario section 'obstacle'"
scenario-unknown-key-initial.yaml:
  desc: "'qq' for 'q' in initial"
  line: 7
  column: 11
  message: "unknown parameter 'qq'"
scenario-unknown-key-box.yaml:
  desc: "'positon' in a box"
  line: 14
  column: 22
  message: "unknown parameter 'positon'"
scenario-unknown-key-model-errors.yaml:
  desc: "'mas' for 'mass'"
  line: 7
  column: 16
  message: "unknown parameter 'mas'"
scenario-unknown-key-fall.yaml:
  desc: "'height' for 'base_height'"
  line: 7
  column: 8
  message: "unknown parameter 'height'"
scenario-unknown-key-target.yaml:
  desc: "'pos' for 'position'"
  line: 8
  column: 12
  message: "unknown parameter 'pos'"
scenario-unknown-obstacle-kind.yaml:
  desc: "'cube' for 'box'"
  line: 14
  column: 5
  message: "cube"
scenario-unknown-fault-kind.yaml:
  desc: "fault 'broken'"
  line: 15
  column: 48
  message: "broken"
scenario-duration-wrong-type.yaml:
  desc: "the duration spelt out"
  line: 5
  column: 11
  message: "fourteen"
scenario-duration-wrong-unit.yaml:
  desc: "a duration in metres"
  line: 5
  column: 11
  message: "length"
scenario-duration-unknown-unit.yaml:
  desc: "'sec' for 's'"
  line: 5
  column: 11
  message: "unknown unit 'sec'"
scenario-duration-hours.yaml:
  desc: "hours are not a unit"
  line: 5
  column: 11
  message: "unknown unit 'h'"
scenario-duration-negative.yaml:
  desc: "a negative duration"
  line: 5
  column: 11
  message: "duration"
scenario-duration-zero.yaml:
  desc: "a zero duration"
  line: 5
  column: 11
  message: "duration"
scenario-duration-empty.yaml:
  desc: "a duration with no value"
  line: 5
  column: 10
  message: "duration"
scenario-duration-list.yaml:
  desc: "a duration given as a list"
  line: 5
  column: 11
  message: "duration"
scenario-duration-nan.yaml:
  desc: "a NaN duration"
  line: 5
  column: 11
  message: "finite"
scenario-waypoint-duration-wrong-unit.yaml:
  desc: "a waypoint duration in degrees"
  line: 12
  column: 55
  message: "angle"
scenario-waypoint-duration-negative.yaml:
  desc: "a negative waypoint duration"
  line: 12
  column: 55
  message: "duration"
scenario-timestep-zero.yaml:
  desc: "a zero physics time step"
  line: 7
  column: 11
  message: "timestep"
scenario-seed-fractional.yaml:
  desc: "a fractional seed"
  line: 6
  column: 7
  message: "integer"
scenario-seed-negative.yaml:
  desc: "a negative seed"
  line: 6
  column: 7
  message: "seed"
scenario-seed-string.yaml:
  desc: "the seed spelt out"
  line: 6
  column: 7
  message: "one"
scenario-initial-as-list.yaml:
  desc: "initial given as a bare list"
  line: 7
  column: 10
  message: "named arguments"
scenario-obstacles-as-mapping.yaml:
  desc: "obstacles written as a mapping"
  line: 14
  column: 3
  message: "list"
scenario-targets-as-list.yaml:
  desc: "targets written as a list"
  line: 8
  column: 3
  message: "targets"
scenario-overrides-as-list.yaml:
  desc: "overrides written as a list"
  line: 10
  column: 3
  message: "overrides"
scenario-relative-not-bool.yaml:
  desc: "'sometimes' for a boolean"
  line: 8
  column: 57
  message: "sometimes"
scenario-waypoints-not-list.yaml:
  desc: "waypoints given as a number"
  line: 10
  column: 14
  message: "waypoints"
scenario-missing-scenario-name.yaml:
  desc: "no 'scenario:' key"
  line: 1
  column: 1
  message: "missing 'scenario"
scenario-missing-duration.yaml:
  desc: "no duration"
  line: 1
  column: 1
  message: "missing required parameter 'duration'"
scenario-document-is-list.yaml:
  desc: "a scenario written as a list"
  line: 2
  column: 1
  message: "mapping"
scenario-empty.yaml:
  desc: "an empty scenario file"
  line: 1
  column: 1
  message: "empty"
scenario-overrides-unknown-unit.yaml:
  desc: "'/sec^2' for '/s^2' in an override"
  line: 10
  column: 15
  message: "unknown unit '/sec^2'"
  spec: specs/talos_balance.stack.yaml
scenario-overrides-unknown-unit-gain.yaml:
  desc: "'/sec' for '/s' in an override"
  line: 14
  column: 19
  message: "unknown unit '/sec'"
  spec: specs/ur5_skin.stack
scenario-overrides-wrong-dimension.yaml:
  desc: "a stiffness override given as a rate"
  line: 10
  column: 15
  message: "rate"
  spec: specs/talos_balance.stack.yaml
scenario-overrides-unknown-task.yaml:
  desc: "'rech' for 'reach'"
  line: 10
  column: 3
  message: "override of unknown task 'rech'"
  spec: specs/talos_balance.stack.yaml
scenario-overrides-unknown-parameter.yaml:
  desc: "'kpp' for 'kp'"
  line: 10
  column: 11
  message: "unknown parameter 'kpp'"
  spec: specs/talos_balance.stack.yaml
scenario-overrides-negative.yaml:
  desc: "a negative stiffness override"
  line: 10
  column: 15
  message: "kp"
  spec: specs/talos_balance.stack.yaml
scenario-overrides-nan.yaml:
  desc: "a NaN override"
  line: 10
  column: 15
  message: "finite"
  spec: specs/talos_balance.stack.yaml
scenario-overrides-not-mapping.yaml:
  desc: "an override without its parameter name"
  line: 10
  column: 10
  message: "mapping"
  spec: specs/talos_balance.stack.yaml
scenario-overrides-velocity-gain-on-torque.yaml:
  desc: "a velocity-mode gain overriding a torque-mode task"
  line: 10
  column: 11
  message: "kp"
  spec: specs/talos_balance.stack.yaml
scenario-cell-out-of-range.yaml:
  desc: "cell 8 of an 8-cell ring (0..7)"
  line: 11
  column: 13
  message: "cell 8"
  spec: specs/ur5_skin.stack
scenario-cell-out-of-range-99.yaml:
  desc: "cell 99 of an 8-cell ring"
  line: 11
  column: 13
  message: "cell 99"
  spec: specs/ur5_skin.stack
scenario-fault-cell-out-of-range.yaml:
  desc: "a sensor fault on cell 8 of 0..7"
  line: 15
  column: 38
  message: "cell 8"
  spec: specs/ur5_skin.stack
scenario-cell-negative.yaml:
  desc: "cell -1"
  line: 11
  column: 13
  message: "cell"
scenario-cell-listed-twice.yaml:
  desc: "the same cell profiled twice"
  line: 15
  column: 7
  message: "cell 0 listed twice"
scenario-synthetic-unknown-sensor.yaml:
  desc: "synthetic distances for 'skn'"
  line: 7
  column: 11
  message: "skn"
  spec: specs/ur5_skin.stack
scenario-fault-unknown-sensor.yaml:
  desc: "a sensor fault on sensor 'skn'"
  line: 15
  column: 26
  message: "skn"
  spec: specs/ur5_skin.stack
scenario-sample-times-decrease.yaml:
  desc: "sample times going backwards"
  line: 15
  column: 18
  message: "decrease"
scenario-sample-distance-negative.yaml:
  desc: "a negative synthetic distance"
  line: 14
  column: 33
  message: "distance"
scenario-fault-ends-before-start.yaml:
  desc: "a sensor fault ending before it starts"
  line: 15
  column: 70
  message: "ends before it starts"
scenario-initial-q-too-short.yaml:
  desc: "an initial q of 5 values for the UR5"
  line: 7
  column: 14
  message: "5 values"
scenario-initial-q-too-long.yaml:
  desc: "an initial q of 7 values for the UR5"
  line: 7
  column: 14
  message: "7 values"
  spec: specs/ur5_skin.stack
scenario-initial-q-talos-size.yaml:
  desc: "a UR5 posture as Talos' initial q"
  line: 6
  column: 14
  message: "6 values"
  spec: specs/talos_balance.stack.yaml
scenario-initial-q-and-state.yaml:
  desc: "initial with both q and state"
  line: 7
  column: 10
  message: "exactly one"
scenario-initial-empty.yaml:
  desc: "initial with neither q nor state"
  line: 7
  column: 10
  message: "exactly one"
scenario-initial-unknown-state.yaml:
  desc: "'half_siting' for 'half_sitting'"
  line: 6
  column: 18
  message: "half_siting"
scenario-initial-q-nan.yaml:
  desc: "NaN in the initial posture"
  line: 7
  column: 19
  message: "'nan'"
scenario-initial-q-wrong-unit.yaml:
  desc: "joint angles in mm"
  line: 7
  column: 38
  message: "length"
scenario-waypoint-wrong-size.yaml:
  desc: "a 4-value waypoint for the UR5"
  line: 12
  column: 7
  message: "4 joint values"
scenario-waypoint-unknown-joint.yaml:
  desc: "a misspelled joint in a scenario waypoint"
  line: 12
  column: 8
  message: "elbow_jont"
scenario-trajectory-unknown-reference.yaml:
  desc: "waypoints for a reference the spec does not have"
  line: 9
  column: 14
  message: "traj"
  spec: specs/ur5_skin.stack
scenario-target-unknown-reference.yaml:
  desc: "a target for a reference the spec does not have"
  line: 8
  column: 3
  message: "goal"
  spec: specs/talos_balance.stack.yaml
scenario-target-position-two-values.yaml:
  desc: "a 2-value target position"
  line: 8
  column: 22
  message: "got 2"
scenario-robot-mismatch.yaml:
  desc: "a Talos scenario checked with the UR5 spec"
  line: 3
  column: 8
  message: "talos"
  spec: specs/ur5_skin.stack
scenario-robot-unknown.yaml:
  desc: "a misspelled robot name"
  line: 3
  column: 8
  message: "ur55"
  spec: specs/ur5_skin.stack
scenario-box-size-two-values.yaml:
  desc: "a 2-value box size"
  line: 14
  column: 59
  message: "got 2"
scenario-box-size-negative.yaml:
  desc: "a negative box edge"
  line: 14
  column: 65
  message: "size"
scenario-box-size-missing.yaml:
  desc: "a box without its size"
  line: 14
  column: 5
  message: "size"
scenario-sphere-radius-zero.yaml:
  desc: "a sphere of radius 0"
  line: 14
  column: 34
  message: "radius"
scenario-capsule-length-negative.yaml:
  desc: "a capsule of negative length"
  line: 14
  column: 48
  message: "length"
scenario-obstacle-duplicate-name.yaml:
  desc: "two obstacles named 'box'"
  line: 15
  column: 20
  message: "duplicate obstacle name 'box'"
scenario-obstacle-path-times.yaml:
  desc: "a moving obstacle going back in time"
  line: 15
  column: 46
  message: "path times must increase"
scenario-obstacle-position-two-values.yaml:
  desc: "a 2-value obstacle position"
  line: 14
  column: 32
  message: "got 2"
scenario-push-unknown-body.yaml:
  desc: "a push on a misspelled link"
  line: 13
  column: 31
  message: "forearm_lnk"
scenario-push-force-wrong-unit.yaml:
  desc: "a push force in metres"
  line: 13
  column: 64
  message: "length"
scenario-push-duration-zero.yaml:
  desc: "a push lasting 0 ms"
  line: 13
  column: 83
  message: "duration"
scenario-push-missing-force.yaml:
  desc: "a push without a force"
  line: 13
  column: 18
  message: "force"
scenario-model-errors-mass-100.yaml:
  desc: "a model mass error of 100 %"
  line: 7
  column: 22
  message: "mass"
scenario-model-errors-com-negative.yaml:
  desc: "a negative model CoM error"
  line: 7
  column: 33
  message: "com"
scenario-fall-height-negative.yaml:
  desc: "a negative fall height"
  line: 7
  column: 21
  message: "base_height"
scenario-phase-ends-before-start.yaml:
  desc: "a phase ending before it starts"
  line: 14
  column: 35
  message: "ends before it starts"
scenario-phase-missing-name.yaml:
  desc: "a phase without a name"
  line: 14
  column: 5
  message: "name"
scenario-duplicate-key.yaml:
  desc: "the seed given twice"
  line: 7
  column: 1
  message: "duplicate key 'seed'"
scenario-duplicate-target.yaml:
  desc: "the same target twice"
  line: 9
  column: 3
  message: "duplicate key 'target'"
scenario-tab-indent.yaml:
  desc: "a tab in the indentation"
  line: 9
  column: 1
  message: "tab"
scenario-unclosed-quote.yaml:
  desc: "a quote that is never closed"
  line: 7
  column: 14
  message: "quote"
scenario-unclosed-bracket.yaml:
  desc: "a list closed with '}'"
  line: 14
  column: 79
  message: "']'"
scenario-undefined-alias.yaml:
  desc: "an alias to an undefined anchor"
  line: 5
  column: 11
  message: "trial_duration"
scenario-bad-indentation.yaml:
  desc: "'waypoints' indented by one space"
  line: 10
  column: 2
  message: "indent"
scenario-description-mapping.yaml:
  desc: "a description given as a mapping"
  line: 3
  column: 14
  message: "description"
limits-oversized-1mb.stack:
  desc: "1.2 MB of comments after a valid spec: the bound is crossed at byte 1,000,001"
  line: 9904
  column: 85
  message: "limited to"
  generate: oversized_text
limits-oversized-1mb-scenario.yaml:
  desc: "a scenario with a 1.2 MB description"
  line: 3
  column: 999966
  message: "limited to"
  generate: oversized_scenario
limits-long-list.stack:
  desc: "a posture with 30,000 joint values (under 1 MB) for a 6-joint robot"
  line: 4
  column: 34
  message: "joint values"
  generate: long_list
limits-many-lines.stack.yaml:
  desc: "20,000 stack entries, the last one misspelled"
  line: 5004
  column: 5
  message: "unknown task kind"
  generate: many_levels
spec-friction-model-cone.stack:
  desc: "the exact second-order cone is rejected, never lowered as a pyramid"
  line: 16
  column: 48
  message: "not available"
spec-capture-terms-without-robust.stack:
  desc: "terms all on a classic capture point"
  line: 17
  column: 48
  message: "terms all needs robust"
spec-capture-chance-without-risk.stack:
  desc: "chance rows without a risk"
  line: 17
  column: 49
  message: "chance needs risk"
