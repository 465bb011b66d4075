//! `#[derive(Variables)]` and `#[derive(Enumeration)]`: the FMU's variables declared on the
//! fields that hold them, in the style of rust-fmi's `fmi-export` (FMI 3 only) and Hopsan's
//! `addConstant`, for FMI 2.0.
//!
//! A struct that derives `Variables` gives every field one of:
//! - `#[variable(vr = 12, name = "valve.w_A", unit = "m", start = 0.012, min = 0.0,
//!   exclusive_min, max = 10.0, description = "...")]`: the field is the variable's value;
//! - `#[variable(..., targets(w_a, w_b))]` on a struct-typed field: one variable whose value
//!   goes to each listed path inside that field (get reads the first);
//! - `#[nested]`: a struct that declares its own variables;
//! - `#[internal]`: a constant or state of the component that is not an FMU variable.
//!
//! A field with none of them does not compile, so a parameter cannot be added without a
//! declaration. `#[variable(..., targets(a.b, c.d))]` on the struct itself declares a variable
//! shared by several fields (the fluid's density in every orifice). Further keys: `causality =
//! input | output | parameter` (default parameter), `variability = fixed | tunable |
//! continuous`, `display_unit = "bar"`, and the flag `enumeration` for a field whose type
//! derives `Enumeration` (an FMI Integer, numbered in its own value-reference space; on the
//! struct, `enum_type = T` names the type).
//!
//! Generated: `Variables::declare` (the table), `set_real`/`get_real`/`set_integer`/
//! `get_integer` by value reference (recursing into nested fields), and an associated
//! `NAME_START` constant for each real start value, so a component's `Default` uses the
//! declared start instead of repeating it. A generic struct `S<T>` (all fields declared
//! scalars, as the inputs and outputs are) gets `gather(&[T]) -> S<T>` and `scatter(&self,
//! &mut [T])` by value reference instead.
//! Why a derive and not `macro_rules!`: the attributes read as fmi-export's, keys may come in
//! any order and be left out, and a missing declaration is a compile error that names the field.

use proc_macro::TokenStream;
use proc_macro2::{Span, TokenStream as Tokens};
use quote::{format_ident, quote};
use syn::punctuated::Punctuated;
use syn::{parse_macro_input, Attribute, Data, DeriveInput, Expr, Fields, Ident, LitStr, Token};

#[derive(Default)]
struct Decl {
    vr: Option<Expr>,
    name: Option<LitStr>,
    causality: Option<Ident>,
    variability: Option<Ident>,
    unit: Option<LitStr>,
    display_unit: Option<LitStr>,
    start: Option<Expr>,
    min: Option<Expr>,
    max: Option<Expr>,
    exclusive_min: bool,
    description: Option<LitStr>,
    enumeration: bool,
    enum_type: Option<syn::Type>,
    targets: Vec<Vec<Ident>>,
    span: Option<Span>,
}

fn parse_decl(attr: &Attribute) -> syn::Result<Decl> {
    let mut d = Decl {
        span: Some(attr.pound_token.span),
        ..Decl::default()
    };
    attr.parse_nested_meta(|meta| {
        let key = meta
            .path
            .get_ident()
            .map(|i| i.to_string())
            .unwrap_or_default();
        match key.as_str() {
            "vr" => d.vr = Some(meta.value()?.parse()?),
            "name" => d.name = Some(meta.value()?.parse()?),
            "causality" => d.causality = Some(meta.value()?.parse()?),
            "variability" => d.variability = Some(meta.value()?.parse()?),
            "unit" => d.unit = Some(meta.value()?.parse()?),
            "display_unit" => d.display_unit = Some(meta.value()?.parse()?),
            "start" => d.start = Some(meta.value()?.parse()?),
            "min" => d.min = Some(meta.value()?.parse()?),
            "max" => d.max = Some(meta.value()?.parse()?),
            "description" => d.description = Some(meta.value()?.parse()?),
            "exclusive_min" => d.exclusive_min = true,
            "enumeration" => d.enumeration = true,
            "enum_type" => d.enum_type = Some(meta.value()?.parse()?),
            "targets" => {
                let content;
                syn::parenthesized!(content in meta.input);
                let paths = Punctuated::<DotPath, Token![,]>::parse_terminated(&content)?;
                d.targets = paths.into_iter().map(|p| p.0).collect();
            }
            _ => return Err(meta.error(format!("unknown key `{key}` in #[variable(...)]"))),
        }
        Ok(())
    })?;
    let span = attr.pound_token.span;
    if d.vr.is_none() || d.name.is_none() || d.description.is_none() {
        return Err(syn::Error::new(
            span,
            "#[variable(...)] needs vr, name and description",
        ));
    }
    if !d.enumeration && d.unit.is_none() {
        return Err(syn::Error::new(
            span,
            "a real #[variable(...)] needs a unit (\"1\" when dimensionless)",
        ));
    }
    Ok(d)
}

/// `a.b.c` inside `targets(...)`.
struct DotPath(Vec<Ident>);

impl syn::parse::Parse for DotPath {
    fn parse(input: syn::parse::ParseStream) -> syn::Result<Self> {
        let p = Punctuated::<Ident, Token![.]>::parse_separated_nonempty(input)?;
        Ok(DotPath(p.into_iter().collect()))
    }
}

/// The const name for a variable's start value: its last name segment, upper case.
fn start_const(name: &LitStr) -> Ident {
    let full = name.value();
    let last = full.rsplit('.').next().unwrap_or(&full);
    let up: String = last
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() {
                c.to_ascii_uppercase()
            } else {
                '_'
            }
        })
        .collect();
    format_ident!("{}_START", up)
}

fn declaration(d: &Decl, ty: Option<&syn::Type>) -> syn::Result<Tokens> {
    let (vr, name, description) = (&d.vr, &d.name, &d.description);
    let causality = match d.causality.as_ref().map(|c| c.to_string()).as_deref() {
        None | Some("parameter") => quote!(Parameter),
        Some("input") => quote!(Input),
        Some("output") => quote!(Output),
        Some(c) => {
            return Err(syn::Error::new(
                d.span.unwrap(),
                format!("causality `{c}`: input, output or parameter"),
            ))
        }
    };
    let variability = match d.variability.as_ref().map(|c| c.to_string()).as_deref() {
        None if d.causality.is_none() || d.causality.as_ref().unwrap() == "parameter" => {
            quote!(Fixed)
        }
        None | Some("continuous") => quote!(Continuous),
        Some("fixed") => quote!(Fixed),
        Some("tunable") => quote!(Tunable),
        Some(v) => {
            return Err(syn::Error::new(
                d.span.unwrap(),
                format!("variability `{v}`: fixed, tunable or continuous"),
            ))
        }
    };
    if d.enumeration {
        let ty = d.enum_type.as_ref().or(ty).ok_or_else(|| {
            syn::Error::new(
                d.span.unwrap(),
                "an enumeration on a struct names its type: enum_type = T",
            )
        })?;
        let start = match &d.start {
            Some(s) => quote!(<#ty as crate::fmi2::declare::Enumeration>::index(#s)),
            None => quote!(<#ty as crate::fmi2::declare::Enumeration>::index(
                <#ty as ::core::default::Default>::default()
            )),
        };
        return Ok(quote! {
            out.enumeration(crate::fmi2::EnumVariable {
                vr: #vr,
                name: #name,
                type_name: <#ty as crate::fmi2::declare::Enumeration>::TYPE_NAME,
                items: <#ty as crate::fmi2::declare::Enumeration>::ITEMS,
                item_descriptions: <#ty as crate::fmi2::declare::Enumeration>::ITEM_DESCRIPTIONS,
                start: #start,
                description: #description,
            });
        });
    }
    let unit = &d.unit;
    let display_unit = d
        .display_unit
        .as_ref()
        .map(|u| quote!(#u))
        .unwrap_or(quote!(""));
    let start = d.start.as_ref().map(|s| quote!(#s)).unwrap_or(quote!(0.0));
    let min = d
        .min
        .as_ref()
        .map(|s| quote!(#s))
        .unwrap_or(quote!(f64::NEG_INFINITY));
    let max = d
        .max
        .as_ref()
        .map(|s| quote!(#s))
        .unwrap_or(quote!(f64::INFINITY));
    let exclusive = d.exclusive_min;
    Ok(quote! {
        out.real(crate::fmi2::Variable {
            vr: #vr,
            name: #name,
            causality: crate::fmi2::Causality::#causality,
            variability: crate::fmi2::Variability::#variability,
            unit: #unit,
            display_unit: #display_unit,
            start: #start,
            min: #min,
            min_exclusive: #exclusive,
            max: #max,
            description: #description,
        });
    })
}

/// `self.field.a.b` for each target (or `self.field` when there are none).
fn places(field: Option<&Ident>, d: &Decl) -> Vec<Tokens> {
    let base = match field {
        Some(f) => quote!(self.#f),
        None => quote!(self),
    };
    if d.targets.is_empty() {
        return vec![base];
    }
    d.targets.iter().map(|p| quote!(#base #(. #p)*)).collect()
}

#[proc_macro_derive(Variables, attributes(variable, nested, internal))]
pub fn derive_variables(input: TokenStream) -> TokenStream {
    let input = parse_macro_input!(input as DeriveInput);
    match variables(&input) {
        Ok(t) => t.into(),
        Err(e) => e.to_compile_error().into(),
    }
}

fn variables(input: &DeriveInput) -> syn::Result<Tokens> {
    let ident = &input.ident;
    let Data::Struct(data) = &input.data else {
        return Err(syn::Error::new_spanned(
            ident,
            "Variables derives on structs",
        ));
    };
    let Fields::Named(fields) = &data.fields else {
        return Err(syn::Error::new_spanned(
            ident,
            "Variables needs named fields",
        ));
    };
    // (field, declaration, field type) for field-level declarations; None field for the struct's.
    let mut decls: Vec<(Option<Ident>, Decl, Option<syn::Type>)> = Vec::new();
    for a in input.attrs.iter().filter(|a| a.path().is_ident("variable")) {
        let d = parse_decl(a)?;
        if d.targets.is_empty() {
            return Err(syn::Error::new(
                a.pound_token.span,
                "a #[variable(...)] on a struct needs targets(...)",
            ));
        }
        decls.push((None, d, None));
    }
    let targeted: Vec<String> = decls
        .iter()
        .flat_map(|(_, d, _)| d.targets.iter().map(|p| p[0].to_string()))
        .collect();
    let mut nested: Vec<Ident> = Vec::new();
    let mut scalars: Vec<(Ident, Expr)> = Vec::new();
    for f in &fields.named {
        let name = f.ident.clone().unwrap();
        let mut covered = targeted.contains(&name.to_string());
        for a in &f.attrs {
            if a.path().is_ident("variable") {
                let d = parse_decl(a)?;
                if d.targets.is_empty() {
                    scalars.push((name.clone(), d.vr.clone().unwrap()));
                }
                decls.push((Some(name.clone()), d, Some(f.ty.clone())));
                covered = true;
            } else if a.path().is_ident("nested") {
                nested.push(name.clone());
                covered = true;
            } else if a.path().is_ident("internal") {
                covered = true;
            }
        }
        if !covered {
            return Err(syn::Error::new_spanned(
                &name,
                format!(
                    "field `{name}` of `{ident}` (which derives Variables) needs #[variable(...)] \
                     if the FMU exposes it, #[nested] if it declares its own, or #[internal] \
                     for a constant or state of the component that is no FMU variable"
                ),
            ));
        }
    }
    let mut body = Vec::new();
    for (_, d, ty) in &decls {
        body.push(declaration(d, ty.as_ref())?);
    }
    let generics = &input.generics;
    let (impl_g, ty_g, where_g) = generics.split_for_impl();
    let nested_types: Vec<&syn::Type> = fields
        .named
        .iter()
        .filter(|f| nested.contains(f.ident.as_ref().unwrap()))
        .map(|f| &f.ty)
        .collect();
    if !generics.params.is_empty() {
        if !nested.is_empty()
            || decls
                .iter()
                .any(|(f, d, _)| f.is_none() || !d.targets.is_empty())
        {
            return Err(syn::Error::new_spanned(
                ident,
                "a generic struct that derives Variables holds declared scalars only",
            ));
        }
        let names: Vec<&Ident> = scalars.iter().map(|(n, _)| n).collect();
        let vrs: Vec<&Expr> = scalars.iter().map(|(_, v)| v).collect();
        return Ok(quote! {
            impl #impl_g crate::fmi2::declare::Variables for #ident #ty_g #where_g {
                fn declare(out: &mut crate::fmi2::declare::Declarations) {
                    #(#body)*
                }
            }
            impl<T: Copy> #ident<T> {
                /// The values by value reference.
                pub fn gather(r: &[T]) -> Self {
                    #ident { #(#names: r[(#vrs) as usize],)* }
                }
                /// Writes the values by value reference.
                pub fn scatter(&self, r: &mut [T]) {
                    #(r[(#vrs) as usize] = self.#names;)*
                }
            }
        });
    }
    let mut set_real = Vec::new();
    let mut get_real = Vec::new();
    let mut set_int = Vec::new();
    let mut get_int = Vec::new();
    let mut consts = Vec::new();
    for (f, d, ty) in &decls {
        let vr = d.vr.as_ref().unwrap();
        let p = places(f.as_ref(), d);
        let first = &p[0];
        if d.enumeration {
            let ty = d.enum_type.as_ref().or(ty.as_ref()).unwrap();
            set_int.push(quote! {
                #vr => match <#ty as crate::fmi2::declare::Enumeration>::from_index(v) {
                    Some(e) => { #(#p = e;)* true }
                    None => false,
                },
            });
            get_int.push(quote! {
                #vr => Some(crate::fmi2::declare::Enumeration::index(#first)),
            });
        } else {
            set_real.push(quote!(#vr => { #(#p = v;)* true }));
            get_real.push(quote!(#vr => Some(#first)));
            if let Some(s) = &d.start {
                let c = start_const(d.name.as_ref().unwrap());
                let doc = format!("Declared start of `{}`.", d.name.as_ref().unwrap().value());
                consts.push(quote!(#[doc = #doc] pub const #c: f64 = #s;));
            }
        }
    }
    Ok(quote! {
        impl crate::fmi2::declare::Variables for #ident {
            fn declare(out: &mut crate::fmi2::declare::Declarations) {
                #(#body)*
                #(<#nested_types as crate::fmi2::declare::Variables>::declare(out);)*
            }
            #[allow(clippy::match_single_binding)]
            fn set_real(&mut self, vr: u32, v: f64) -> bool {
                match vr {
                    #(#set_real,)*
                    _ => false #(|| self.#nested.set_real(vr, v))*,
                }
            }
            #[allow(clippy::match_single_binding)]
            fn get_real(&self, vr: u32) -> Option<f64> {
                match vr {
                    #(#get_real,)*
                    _ => None #(.or_else(|| self.#nested.get_real(vr)))*,
                }
            }
            #[allow(clippy::match_single_binding)]
            fn set_integer(&mut self, vr: u32, v: i32) -> bool {
                match vr {
                    #(#set_int)*
                    _ => false #(|| self.#nested.set_integer(vr, v))*,
                }
            }
            #[allow(clippy::match_single_binding)]
            fn get_integer(&self, vr: u32) -> Option<i32> {
                match vr {
                    #(#get_int)*
                    _ => None #(.or_else(|| self.#nested.get_integer(vr)))*,
                }
            }
        }
        impl #ident {
            #(#consts)*
        }
    })
}

/// Items of an FMI enumeration from a fieldless Rust enum: `#[enumeration(name = "SupplyModel")]`
/// on the enum, `#[item(name = "ideal_source")]` on each variant (default: the variant's name in
/// snake case), each variant's doc comment as its description. Values are 1, 2, ... in order.
#[proc_macro_derive(Enumeration, attributes(enumeration, item))]
pub fn derive_enumeration(input: TokenStream) -> TokenStream {
    let input = parse_macro_input!(input as DeriveInput);
    match enumeration(&input) {
        Ok(t) => t.into(),
        Err(e) => e.to_compile_error().into(),
    }
}

fn doc_text(attrs: &[Attribute]) -> String {
    let mut lines = Vec::new();
    for a in attrs.iter().filter(|a| a.path().is_ident("doc")) {
        if let syn::Meta::NameValue(nv) = &a.meta {
            if let Expr::Lit(syn::ExprLit {
                lit: syn::Lit::Str(s),
                ..
            }) = &nv.value
            {
                lines.push(s.value().trim().to_string());
            }
        }
    }
    let text = lines.join(" ");
    text.trim_end_matches('.').to_string()
}

fn snake(name: &str) -> String {
    let mut s = String::new();
    for (i, c) in name.chars().enumerate() {
        if c.is_ascii_uppercase() {
            if i > 0 {
                s.push('_');
            }
            s.push(c.to_ascii_lowercase());
        } else {
            s.push(c);
        }
    }
    s
}

fn enumeration(input: &DeriveInput) -> syn::Result<Tokens> {
    let ident = &input.ident;
    let Data::Enum(data) = &input.data else {
        return Err(syn::Error::new_spanned(
            ident,
            "Enumeration derives on enums",
        ));
    };
    let mut type_name = ident.to_string();
    for a in input
        .attrs
        .iter()
        .filter(|a| a.path().is_ident("enumeration"))
    {
        a.parse_nested_meta(|meta| {
            if meta.path.is_ident("name") {
                type_name = meta.value()?.parse::<LitStr>()?.value();
                Ok(())
            } else {
                Err(meta.error("#[enumeration(name = \"...\")]"))
            }
        })?;
    }
    let mut variants = Vec::new();
    let mut items = Vec::new();
    let mut descriptions = Vec::new();
    for v in &data.variants {
        if !matches!(v.fields, Fields::Unit) {
            return Err(syn::Error::new_spanned(
                v,
                "enumeration items carry no data",
            ));
        }
        let mut item = snake(&v.ident.to_string());
        for a in v.attrs.iter().filter(|a| a.path().is_ident("item")) {
            a.parse_nested_meta(|meta| {
                if meta.path.is_ident("name") {
                    item = meta.value()?.parse::<LitStr>()?.value();
                    Ok(())
                } else {
                    Err(meta.error("#[item(name = \"...\")]"))
                }
            })?;
        }
        let d = doc_text(&v.attrs);
        if d.is_empty() {
            return Err(syn::Error::new_spanned(
                v,
                "each enumeration item needs a doc comment: its description",
            ));
        }
        variants.push(v.ident.clone());
        items.push(item);
        descriptions.push(d);
    }
    let index: Vec<i32> = (1..=variants.len() as i32).collect();
    Ok(quote! {
        impl crate::fmi2::declare::Enumeration for #ident {
            const TYPE_NAME: &'static str = #type_name;
            const ITEMS: &'static [&'static str] = &[#(#items),*];
            const ITEM_DESCRIPTIONS: &'static [&'static str] = &[#(#descriptions),*];
            fn index(self) -> i32 {
                match self { #(#ident::#variants => #index,)* }
            }
            fn from_index(i: i32) -> Option<Self> {
                match i { #(#index => Some(#ident::#variants),)* _ => None }
            }
        }
    })
}
