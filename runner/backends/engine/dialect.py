"""A fast parser for the ST dialect this project writes, making blark's trees.

blark's grammar (``blark/iec.lark``) is ambiguous and needs Earley with a
dynamic lexer, about a quarter of a millisecond per character here
(``docs/benchmarks.md``).  The grammar below is that grammar narrowed to the
constructs the project's own ST uses (``plc/``, ``tests/fixtures/``; the rules
of ``../shared/notes/st-dialect.md``) with the same rule names, the same
optional parts (so the same ``None`` placeholders) and the same terminal
names, so that a declaration it accepts gets the tree blark makes of it,
token for token and position for position; blark's own transformer then
turns it into the same ``SourceCode`` (``tests/backends/test_engine_parse.py``
proves it on every ``.st`` of the project and on synthetic declarations).

What it leaves out is refused, never parsed differently: the caller
(:mod:`runner.backends.engine.parse`) hands a refused declaration to blark's
full grammar.  Where blark's grammar reads a text more than one way, this
grammar either gives the reading blark chooses (a named type with a value:
blark's ``simple_spec_init``; ``f(a := 1)``: a named argument; ``END_IF;``:
the ``;`` is the block's; a hex or digit case label: an integer; each shown by
the trees of ``plc/`` and by the tests' texts) or leaves the text out:

- a statement ends with exactly one ``;`` (blark's ``";"+`` against its empty
  statement), a block closer (``END_IF``) with at most one, which blark
  gives the block; ``END_VAR`` and the declarations' closers with none;
- names are blark's IDENTIFIER less the words blark also reads as something
  else (``TRUE``, the elementary type names, the variable attributes), so no
  word can be read two ways;
- a type in a declaration is an elementary type name or a plain name (never a
  dotted one, a pointer, a string with a length or an array written inline),
  an array's elements are of an elementary type;
- a case label is a plain name or an integer; blark reads a name there as an
  enumerated value, and so does this grammar, with the help of a terminal
  that sees the ``:`` after it (LALR(1) alone cannot tell a label from the
  target of an assignment that ends the statement list before it);
- one ``-`` before a number is a unary operator (as blark reads it), never a
  sign of the literal.

LALR with lark's contextual lexer: each parser state lexes only the terminals
it can take.  Terminals of this grammar that blark names otherwise (the real
literal's anonymous pattern, the case label) are renamed after the parse.
"""

from __future__ import annotations

import functools

#: Words blark's IDENTIFIER refuses (``blark/iec.lark``, B.1.1).
_BLARK_KEYWORDS = (
    "ABSTRACT|ACTION|AND|AND_THEN|AT|BY|CASE|CONTINUE|DO|ELSE|ELSIF|END_ACTION|END_CASE"
    "|END_FOR|END_FUNCTION|END_FUNCTIONBLOCK|END_FUNCTION_BLOCK|END_IF|END_INTERFACE"
    "|END_METHOD|END_PROGRAM|END_PROPERTY|END_REPEAT|END_STRUCT|END_TYPE|END_UNION|END_VAR"
    "|END_WHILE|EXIT|EXTENDS|FINAL|FOR|FUNCTION|FUNCTIONBLOCK|FUNCTION_BLOCK|IF|IMPLEMENTS"
    "|INTERFACE|INTERNAL|JMP|METHOD|MOD|NOT|OF|OR|OR_ELSE|PERSISTENT|PRIVATE|PROGRAM|PROPERTY"
    "|PROTECTED|PUBLIC|READ_ONLY|READ_WRITE|REFERENCE|REPEAT|RETURN|STRUCT|THEN|TO|TYPE|UNION"
    "|UNTIL|VAR|VAR_ACCESS|VAR_EXTERNAL|VAR_GLOBAL|VAR_INPUT|VAR_INST|VAR_IN_OUT|VAR_OUTPUT"
    "|VAR_STAT|VAR_TEMP|WHILE|XOR"
)
#: Words blark's IDENTIFIER takes that blark's grammar also reads otherwise:
#: refused as names here, so each is read one way only.
_ALSO_RESERVED = (
    "TRUE|FALSE|SINT|INT|DINT|LINT|USINT|UINT|UDINT|ULINT|REAL|LREAL|BOOL|BYTE|WORD|DWORD"
    "|LWORD|TIME|LTIME|DATE|LDATE|TOD|LTOD|DT|LDT|TIME_OF_DAY|LTIME_OF_DAY|DATE_AND_TIME"
    "|LDATE_AND_TIME|STRING|WSTRING|POINTER|ARRAY|RETAIN|NON_RETAIN|CONSTANT|R_EDGE|F_EDGE"
    "|ANY|ANY_DERIVED|ANY_ELEMENTARY|ANY_MAGNITUDE|ANY_NUM|ANY_REAL|ANY_INT|ANY_BIT"
    "|ANY_STRING|ANY_DATE"
)
_NAME = rf"\b(?!({_BLARK_KEYWORDS}|{_ALSO_RESERVED})\b)[A-Za-z_][A-Za-z0-9_]*\b"

#: Terminals named here as blark's grammar does not name them: this grammar's
#: name -> blark's.  ``__ANON_4`` is the name lark gives the first pattern of
#: blark's ``real_literal`` (the tests compare the tokens with blark's).
RENAMED = {"REAL_DIGITS": "__ANON_4", "CASE_LABEL": "DOTTED_IDENTIFIER"}

GRAMMAR = rf"""
%import common.WS
%ignore WS
// blark's comment pass leaves the comments in place (it only takes apart
// nested ones); "//" comments and pragmas are not the dialect's
MULTI_LINE_COMMENT: "(*" /.*?/s "*)"
%ignore MULTI_LINE_COMMENT

iec_source: _library_element_declaration*

_library_element_declaration: data_type_declaration
                            | function_declaration
                            | function_block_type_declaration
                            | program_declaration

// never lexed: stands for an optional part of blark's rules that the dialect
// leaves out, so that its [ ] still gives blark's None
NEVER: /\x00(?!)/
NEVER2: /\x01(?!)/

IDENTIFIER: /{_NAME}/i
DOTTED_IDENTIFIER: IDENTIFIER ( "." IDENTIFIER )*
// a plain name followed by the ":" (not ":=") or "," of a case label
CASE_LABEL.3: /{_NAME}(?=[ \t\f\r\n]*(:(?!=)|,))/i

// ---------------------------------------------------------------- literals

constant: time_literal
        | numeric_literal
        | boolean_literal

INTEGER.2: /[0-9][0-9_]*/
HEX_STRING: /[0-9A-F][0-9A-F_]*/i
FIXED_POINT.3: INTEGER "." INTEGER
_HEX_PREFIX.4: "16#"

?numeric_literal: real_literal
                | integer_literal

integer_literal: [ NEVER ] any_integer

?any_integer: _HEX_PREFIX HEX_STRING       -> hex_integer
            | integer

integer: INTEGER

REAL_DIGITS.3: /([0-9](_?[0-9])*)\.([0-9](_?[0-9])*)((e|E)(\+|\-)?([0-9](_?[0-9])*))?/
real_literal: [ NEVER ] REAL_DIGITS

boolean_literal: TRUE_VALUE   -> true
               | FALSE_VALUE  -> false

TRUE_VALUE.2: /\bTRUE\b/i
FALSE_VALUE.2: /\bFALSE\b/i

?time_literal: duration

_T_HASH.4: /\b(TIME|T)#/i
duration: _T_HASH [ MINUS ] _interval

_interval: days
         | hours
         | minutes
         | seconds
         | milliseconds

days: FIXED_POINT "d"i
    | INTEGER "d"i "_"? hours
    | INTEGER "d"i

hours: FIXED_POINT "h"i
     | INTEGER "h"i "_"? minutes
     | INTEGER "h"i

minutes: FIXED_POINT "m"i
       | INTEGER "m"i "_"? seconds
       | INTEGER "m"i

seconds: FIXED_POINT "s"i
       | INTEGER "s"i "_"? milliseconds
       | INTEGER "s"i

milliseconds: FIXED_POINT "ms"i
            | INTEGER "ms"i

// ---------------------------------------------------------------- types

_SINT: /\bSINT\b/i
_INT: /\bINT\b/i
_DINT: /\bDINT\b/i
_LINT: /\bLINT\b/i
_USINT: /\bUSINT\b/i
_UINT: /\bUINT\b/i
_UDINT: /\bUDINT\b/i
_ULINT: /\bULINT\b/i
_REAL: /\bREAL\b/i
_LREAL: /\bLREAL\b/i
_BOOL: /\bBOOL\b/i
_BYTE: /\bBYTE\b/i
_WORD: /\bWORD\b/i
_DWORD: /\bDWORD\b/i
_LWORD: /\bLWORD\b/i
_TIME: /\bTIME\b/i

NUMERIC_TYPE_NAME: _SINT | _INT | _DINT | _LINT | _USINT | _UINT | _UDINT | _ULINT
                 | _REAL | _LREAL
DATE_TYPE_NAME: _TIME
BIT_STRING_TYPE_NAME: _BOOL | _BYTE | _WORD | _DWORD | _LWORD

?elementary_type_name: NUMERIC_TYPE_NAME
                     | DATE_TYPE_NAME
                     | BIT_STRING_TYPE_NAME

non_generic_type_name: [ NEVER ] elementary_type_name

data_type_declaration: _TYPE [ NEVER ] _type_declaration ";"* _END_TYPE

_type_declaration: array_type_declaration
                 | structure_type_declaration
                 | enumerated_type_declaration

simple_spec_init: simple_specification [ ":=" expression ]

simple_specification: elementary_type_name
                    | IDENTIFIER

subrange: expression ".." expression

enumerated_type_declaration: IDENTIFIER ":" enumerated_spec_init

enumerated_spec_init: [ NEVER ] enumerated_specification [ NEVER ]

enumerated_specification: "(" enumerated_value ( "," enumerated_value )* ")" [ NEVER ]

enumerated_value: [ NEVER ] DOTTED_IDENTIFIER [ NEVER ]

array_type_declaration: IDENTIFIER ":" array_spec_init

array_spec_init: [ NEVER ] array_specification [ NEVER ]

array_specification: _ARRAY "[" subrange ( "," subrange )* "]" _OF non_generic_type_name

structure_type_declaration: IDENTIFIER [ NEVER ] ":" [ NEVER ] _STRUCT ( structure_element_declaration ";"+ )+ _END_STRUCT

structure_element_declaration: var1_list ":" simple_spec_init

// ---------------------------------------------------------------- variables

?symbolic_variable: multi_element_variable
                  | variable_name

variable_name: IDENTIFIER [ NEVER ]

direct_variable: "%" LOCATION_PREFIX [ SIZE_PREFIX ] INTEGER ( "." INTEGER )*

LOCATION_PREFIX: "I"i
               | "Q"i
               | "M"i

SIZE_PREFIX: "X"i
           | "B"i
           | "W"i
           | "D"i
           | "L"i

subscript_list: "[" expression ( "," expression )* "]" [ NEVER ]

field_selector: [ NEVER ] "." variable_name

multi_element_variable: variable_name ( subscript_list | field_selector )+

VAR_ATTRIB: /\bRETAIN\b/i
          | /\bNON_RETAIN\b/i
          | /\bCONSTANT\b/i

variable_attributes: VAR_ATTRIB+

input_declarations: _VAR_INPUT [ variable_attributes ] ( var1_init_decl ";"+ )+ _END_VAR

output_declarations: _VAR_OUTPUT [ variable_attributes ] var_body _END_VAR

input_output_declarations: _VAR_IN_OUT [ variable_attributes ] var_body _END_VAR

var1: variable_name [ NEVER ]

var1_list: var1 ( "," var1 )*

var1_init_decl: var1_list ":" simple_spec_init

var_body: ( var1_init_decl ";"+ )+

var_declarations: _VAR [ variable_attributes ] var_body _END_VAR

located_var_declarations: _VAR [ variable_attributes ] located_var_decl+ _END_VAR

located_var_decl: variable_name location ":" simple_spec_init ";"+

location: _AT direct_variable

// ---------------------------------------------------------------- POUs

indirect_simple_specification: [ NEVER ] simple_specification [ NEVER ]

function_declaration: _FUNCTION [ NEVER ] IDENTIFIER ":" indirect_simple_specification function_var_block+ statement_list _END_FUNCTION

?function_var_block: input_declarations
                   | output_declarations
                   | input_output_declarations
                   | function_var_declarations

function_var_declarations: _VAR [ variable_attributes ] var_body _END_VAR

FUNCTION_BLOCK: /\bFUNCTION_BLOCK\b/i
END_FUNCTION_BLOCK: /\bEND_FUNCTION_BLOCK\b/i

function_block_type_declaration: FUNCTION_BLOCK [ NEVER ] IDENTIFIER [ NEVER ] [ NEVER2 ] fb_var_declaration* statement_list END_FUNCTION_BLOCK

?fb_var_declaration: input_declarations
                   | output_declarations
                   | input_output_declarations
                   | var_declarations
                   | temp_var_decls

temp_var_decls: _VAR_TEMP var_body _END_VAR

program_declaration: _PROGRAM IDENTIFIER program_var_declarations statement_list _END_PROGRAM

program_var_declarations: program_var_declaration+

?program_var_declaration: input_declarations
                        | output_declarations
                        | input_output_declarations
                        | located_var_declarations
                        | temp_var_decls
                        | var_declarations

// ---------------------------------------------------------------- expressions

LOGICAL_OR: /\bOR\b/i
LOGICAL_XOR: /\bXOR\b/i
LOGICAL_AND: /\bAND\b/i
ASSIGNMENT: ":="
MINUS: "-"

expression: assignment_expression

assignment_expression: or_else_expression

or_else_expression: and_then_expression

and_then_expression: xor_expression ( LOGICAL_OR xor_expression )*

xor_expression: and_expression ( LOGICAL_XOR and_expression )*

and_expression: comparison_expression ( LOGICAL_AND comparison_expression )*

comparison_expression: equality_expression ( EQUALS_OP equality_expression )*

EQUALS_OP.2: "<>" | "="

equality_expression: add_expression ( COMPARE_OP add_expression )*

COMPARE_OP: "<=" | ">=" | "<" | ">"

add_expression: expression_term ( ADD_OPERATOR expression_term )*

ADD_OPERATOR: "+" | "-"

expression_term: unary_expression ( MULTIPLY_OPERATOR unary_expression )*

MULTIPLY_OPERATOR: /\bMOD\b/i | "*" | "/"

unary_expression: [ UNARY_OPERATOR ] primary_expression

UNARY_OPERATOR: /\bNOT\b/i | "-" | "+"

function_call: symbolic_variable "(" param_assignment ( "," param_assignment )* ")"

parenthesized_expression: "(" expression ")"

?primary_expression: parenthesized_expression
                   | function_call
                   | symbolic_variable
                   | constant

// ---------------------------------------------------------------- statements

statement_list: _statement+

_statement: assignment_statement
          | function_call_statement
          | return_statement
          | if_statement
          | case_statement
          | for_statement
          | while_statement
          | repeat_statement
          | exit_statement

assignment_statement: symbolic_variable ASSIGNMENT expression ";"

function_call_statement: function_call ";"

param_assignment: variable_name ":=" expression
                | expression

if_statement: _IF expression _THEN [ statement_list ] ( else_if_clause )* [ else_clause ] _END_IF ";"?
else_if_clause: _ELSIF expression _THEN [ statement_list ]
else_clause: _ELSE [ statement_list ]

case_statement: _CASE expression _OF case_elements [ else_clause ] _END_CASE ";"?

case_elements: case_element+

case_element_statement_list: _statement+

case_element: case_list ":" [ case_element_statement_list ]

case_list: case_list_element ( "," case_list_element )*

?case_list_element: integer_literal
                  | case_label

case_label: [ NEVER ] CASE_LABEL [ NEVER ] -> enumerated_value

?control_variable: symbolic_variable

for_statement: _FOR control_variable ":=" _for_list _DO statement_list _END_FOR ";"?

_for_list: expression _TO expression [ _BY expression ]

while_statement: _WHILE expression _DO statement_list _END_WHILE ";"?

repeat_statement: _REPEAT statement_list _UNTIL expression _END_REPEAT ";"?

return_statement: _RETURN ";"

exit_statement: _EXIT ";"

// ---------------------------------------------------------------- keywords

_ARRAY: /\bARRAY\b/i
_AT: /\bAT\b/i
_BY: /\bBY\b/i
_CASE: /\bCASE\b/i
_DO: /\bDO\b/i
_ELSE: /\bELSE\b/i
_ELSIF: /\bELSIF\b/i
_END_CASE: /\bEND_CASE\b/i
_END_FOR: /\bEND_FOR\b/i
_END_REPEAT: /\bEND_REPEAT\b/i
_EXIT: /\bEXIT\b/i
_FOR: /\bFOR\b/i
_REPEAT: /\bREPEAT\b/i
_RETURN: /\bRETURN\b/i
_TO: /\bTO\b/i
_UNTIL: /\bUNTIL\b/i
_END_FUNCTION: /\bEND_FUNCTION\b/i
_END_IF: /\bEND_IF\b/i
_END_PROGRAM: /\bEND_PROGRAM\b/i
_END_STRUCT: /\bEND_STRUCT\b/i
_END_TYPE: /\bEND_TYPE\b/i
_END_VAR: /\bEND_VAR\b/i
_END_WHILE: /\bEND_WHILE\b/i
_FUNCTION: /\bFUNCTION\b/i
_IF: /\bIF\b/i
_OF: /\bOF\b/i
_PROGRAM: /\bPROGRAM\b/i
_STRUCT: /\bSTRUCT\b/i
_THEN: /\bTHEN\b/i
_TYPE: /\bTYPE\b/i
_VAR: /\bVAR\b/i
_VAR_INPUT: /\bVAR_INPUT\b/i
_VAR_IN_OUT: /\bVAR_IN_OUT\b/i
_VAR_OUTPUT: /\bVAR_OUTPUT\b/i
_VAR_TEMP: /\bVAR_TEMP\b/i
_WHILE: /\bWHILE\b/i
"""


@functools.cache
def parser():
    """The dialect's LALR parser (built once per process, 0.3-0.5 s here)."""
    # start-up: lark only where the engine parses
    import lark

    return lark.Lark(
        GRAMMAR,
        parser="lalr",
        lexer="contextual",
        start="iec_source",
        maybe_placeholders=True,
        propagate_positions=True,
    )


def _rename(tree) -> None:
    """Give the tokens named otherwise here the names blark gives them, and
    the case labels' trees the rule name blark gives them (lark names a tree
    after its rule with a token, after an alias with a plain string)."""
    # start-up: lark only where the engine parses
    from lark import Token, Tree

    stack = [tree]
    while stack:
        node = stack.pop()
        if node.data == "enumerated_value" and not isinstance(node.data, Token):
            node.data = Token("RULE", "enumerated_value")
        for child in node.children:
            if isinstance(child, Tree):
                stack.append(child)
            elif isinstance(child, Token) and child.type in RENAMED:
                child.type = RENAMED[child.type]


def parse_tree(text: str):
    """The ``iec_source`` tree blark would make of ``text`` (a file or a
    declaration, after blark's comment pass); raises lark's error where the
    dialect refuses it."""
    tree = parser().parse(text)
    _rename(tree)
    return tree
